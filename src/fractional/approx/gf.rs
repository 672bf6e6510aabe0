//! Direct discretization of `s^α` through a generating function `w(z⁻¹) ≈ s` (thesis table 3.2,
//! eq 3.58–3.61): `s^α ≈ w(z⁻¹)^α`, expanded in powers of x = z⁻¹ either as a truncated power
//! series (PSE, eq 3.59) or as a continued fraction (CFE, eq 3.60–3.61).
//!
//! Every rule of the family `w = (1/T)(1 − x)/(γ + (1 − γ)x)` with γ ≠ 0 is
//! `w^α = (γT)^-α (1 − x)^α (1 + a x)^-α`, a = (1 − γ)/γ, analytic at x = 0; its Taylor
//! coefficients are the product of two binomial series (for backward Euler, a = 0, they are the
//! Grünwald–Letnikov weights). γ: forward Euler 0, backward Euler 1, Tustin 1/2, Al-Alaoui 7/8,
//! implicit Adams 3/2 (table 3.2 prints its denominator as "z^(-1/3)"; eq 3.58 with γ = 3/2
//! gives `(2/(3T))(1 − z⁻¹)/(1 − z⁻¹/3)`, which is what we use).
//!
//! **CFE** is computed as the diagonal Padé approximant [N/N] of that series: the 2N-th
//! convergent of the regular (C-)continued fraction of a function *is* its [N/N] Padé
//! approximant (Baker & Graves-Morris, *Padé Approximants*, §4.1), so this is the Vinagre/Chen
//! CFE of `((1 − z⁻¹)/(γ + (1−γ)z⁻¹))^α` applied to the composed form, for every rule alike,
//! giving a rational function of order N in z⁻¹. Integer α is rational already and is returned
//! exactly; for |α| > 1 the integer part `w^(±1)` is exact and only the rest is expanded.
//!
//! **Forward Euler** (γ = 0): `w^α = T^-α z^α (1 − z⁻¹)^α` contains the fractional *advance*
//! z^α, which has no expansion in z⁻¹ at all. We replace z^α by the integer shift z^⌊α⌋, which
//! is exact for integer α (α = −1 gives the forward-Euler integrator T/(z − 1)) and causal for
//! α < 1, at the price of a phase lag of (α − ⌊α⌋)·ωT rad; for α ≥ 1 the result is non-causal
//! (one more zero than poles), honestly so.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::fractional::approx::Rule;
use crate::lti::{Domain, Zpk, poly};

/// The first `len` Taylor coefficients of `(1 − x)^α (1 + a x)^-α` (without the scale factor).
fn binomial_product(alpha: f64, a: f64, len: usize) -> Vec<f64> {
    // (1 − x)^α: c_k = c_{k−1} (k − 1 − α)/k.  (1 + a x)^-α: d_k = d_{k−1} · (−a)(k − 1 + α)/k.
    let mut c = vec![1.0; len];
    let mut d = vec![1.0; len];
    for k in 1..len {
        let kf = k as f64;
        c[k] = c[k - 1] * (kf - 1.0 - alpha) / kf;
        d[k] = d[k - 1] * (-a) * (kf - 1.0 + alpha) / kf;
    }
    (0..len)
        .map(|k| (0..=k).map(|j| c[j] * d[k - j]).sum())
        .collect()
}

/// Scale factor and the `a` of `w = scale · (1 − x)/(1 + a x)`; forward Euler has no `a`.
fn rule_parts(rule: Rule, ts: f64) -> (f64, Option<f64>) {
    let g = rule.gamma();
    if g == 0.0 {
        (1.0 / ts, None)
    } else {
        (1.0 / (g * ts), Some((1.0 - g) / g))
    }
}

/// The Taylor coefficients (ascending powers of z⁻¹, `len` of them) of the expanded part of
/// `w(z⁻¹)^α` for `rule`, scale included; for forward Euler this is the backward-Euler series
/// times T^-α, to be shifted by z^⌊α⌋ (see the module doc).
pub fn generating_series(alpha: f64, rule: Rule, ts: f64, len: usize) -> Vec<f64> {
    let (scale, a) = rule_parts(rule, ts);
    let k = scale.powf(alpha);
    binomial_product(alpha, a.unwrap_or(0.0), len)
        .into_iter()
        .map(|c| c * k)
        .collect()
}

/// Smallest singular value ratio accepted in the Padé system before the degree is lowered.
pub const PADE_RCOND: f64 = 1e-12;

/// Diagonal Padé approximant [n/n] of a series `c` (ascending, at least 2n+1 terms): numerator
/// and denominator in ascending powers, denominator normalized to q₀ = 1. `n` is an upper
/// bound: the degree is lowered while the Padé system is numerically singular.
pub fn pade(c: &[f64], n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    if c.len() < 2 * n + 1 {
        return Err(Error::param(
            "series length",
            c.len(),
            format!(
                "at least {} terms for a [{n}/{n}] Padé approximant",
                2 * n + 1
            ),
        ));
    }
    // Robust degree (Gonnet, Güttel & Trefethen, SIAM Rev. 55, 2013): when the Toeplitz system
    // is numerically singular the function is already resolved at a lower degree, and solving
    // it anyway creates spurious pole/zero doublets (often outside the unit circle). Lower the
    // degree until the system is well conditioned.
    let mut n = n;
    while n > 0 {
        let m = DMatrix::from_fn(n, n, |i, j| c[n + i - j]);
        let sv = m.singular_values();
        let (lo, hi) = (sv.min(), sv.max());
        if hi > 0.0 && lo > PADE_RCOND * hi {
            break;
        }
        n -= 1;
    }
    let mut q = vec![1.0];
    if n > 0 {
        // Σ_{j=1..n} q_j c_{n+i−j} = −c_{n+i}, i = 1..n.
        let m = DMatrix::from_fn(n, n, |i, j| c[n + i - j]);
        let rhs = DVector::from_fn(n, |i, _| -c[n + i + 1]);
        let sol = m
            .clone()
            .lu()
            .solve(&rhs)
            .filter(|s| s.iter().all(|v| v.is_finite()))
            .ok_or_else(|| Error::numerical("CFE (Padé)", "singular system: lower the order"))?;
        q.extend(sol.iter());
    }
    let p = (0..=n)
        .map(|k| (0..=k).map(|j| q[j] * c[k - j]).sum())
        .collect();
    Ok((p, q))
}

/// A rational function of x = z⁻¹ (ascending coefficients) times z^shift, as a discrete zpk.
fn from_ascending(num: &[f64], den: &[f64], shift: i32, ts: f64) -> Result<Zpk> {
    let len = num.len().max(den.len());
    let pad = |v: &[f64]| {
        let mut v = v.to_vec();
        v.resize(len, 0.0);
        v
    };
    // Same nominal degree in z (multiply both by z^(len−1)): ascending-in-x read as descending z.
    let (p, q) = (pad(num), pad(den));
    let lead = |v: &[f64]| v.iter().copied().find(|c| *c != 0.0);
    let (Some(pl), Some(ql)) = (lead(&p), lead(&q)) else {
        return Err(Error::numerical("generating function", "zero polynomial"));
    };
    let mut zeros = poly::roots(&p);
    let mut poles = poly::roots(&q);
    let origin = Complex64::new(0.0, 0.0);
    for _ in 0..shift.max(0) {
        zeros.push(origin);
    }
    for _ in 0..(-shift).max(0) {
        poles.push(origin);
    }
    // Cancel exact pole/zero pairs at the origin (pure shifts).
    while let (Some(i), Some(j)) = (
        zeros.iter().position(|z| *z == origin),
        poles.iter().position(|p| *p == origin),
    ) {
        zeros.swap_remove(i);
        poles.swap_remove(j);
    }
    Zpk::new(zeros, poles, pl / ql, Domain::Discrete { ts })
}

/// `w^n` for an integer n, exactly, as (num, den) ascending in x, and the z shift (forward Euler).
fn integer_rule_power(n: i32, rule: Rule, ts: f64) -> (Vec<f64>, Vec<f64>, i32) {
    let (scale, a) = rule_parts(rule, ts);
    let k = scale.powi(n);
    let mut top = vec![k];
    let mut bottom = vec![1.0];
    let (f, g) = (vec![1.0, -1.0], vec![1.0, a.unwrap_or(0.0)]);
    for _ in 0..n.unsigned_abs() {
        let (t, b) = if n > 0 { (&f, &g) } else { (&g, &f) };
        top = poly::mul(&top, t);
        bottom = poly::mul(&bottom, b);
    }
    (top, bottom, if a.is_none() { n } else { 0 })
}

fn check(alpha: f64, n: usize, ts: f64) -> Result<()> {
    if !(alpha.is_finite() && alpha.abs() < 2.0) {
        return Err(Error::param("alpha", alpha, "a finite number in (-2, 2)"));
    }
    if n == 0 {
        return Err(Error::param("order", 0, "an integer ≥ 1"));
    }
    crate::error::check_positive("ts", ts)?;
    Ok(())
}

/// CFE of `w(z⁻¹)^α` for `rule`: a rational function of order `n` in z⁻¹ (see module doc).
pub fn cfe(alpha: f64, n: usize, rule: Rule, ts: f64) -> Result<Zpk> {
    check(alpha, n, ts)?;
    let int = if alpha.abs() > 1.0 || alpha.fract() == 0.0 {
        alpha.trunc() as i32
    } else {
        0
    };
    let frac = alpha - int as f64;
    let (ip, iq, ishift) = integer_rule_power(int, rule, ts);
    let exact = from_ascending(&ip, &iq, ishift, ts)?;
    if frac == 0.0 {
        return Ok(exact);
    }
    let c = generating_series(frac, rule, ts, 2 * n + 1);
    let (p, q) = pade(&c, n)?;
    let shift = if rule == Rule::Euler {
        frac.floor() as i32
    } else {
        0
    };
    from_ascending(&p, &q, shift, ts)?.series(&exact)
}

/// PSE of `w(z⁻¹)^α` for `rule`: the series truncated after z⁻ⁿ (an FIR filter of n + 1
/// taps, memory n samples: the short-memory principle). For backward Euler the taps are the
/// Grünwald–Letnikov weights `T^-α (−1)^k C(α, k)`.
pub fn pse(alpha: f64, n: usize, rule: Rule, ts: f64) -> Result<Zpk> {
    check(alpha, n, ts)?;
    let c = generating_series(alpha, rule, ts, n + 1);
    let shift = if rule == Rule::Euler {
        alpha.floor() as i32
    } else {
        0
    };
    from_ascending(&c, &[1.0], shift, ts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backward_euler_series_are_grunwald_weights() {
        // (1 − x)^0.5 = 1 − x/2 − x²/8 − x³/16 …
        let c = generating_series(0.5, Rule::BackwardEuler, 1.0, 4);
        for (a, b) in c.iter().zip([1.0, -0.5, -0.125, -0.0625]) {
            assert!((a - b).abs() < 1e-15, "{c:?}");
        }
    }

    #[test]
    fn tustin_series_is_odd_log_exponential() {
        // ((1−x)/(1+x))^α = exp(−2α(x + x³/3 + …)) = 1 − 2αx + 2α²x² − (4α³/3 + 2α/3)x³ …
        let a = 0.3;
        let c = generating_series(a, Rule::Tustin, 2.0, 4);
        let want = [
            1.0,
            -2.0 * a,
            2.0 * a * a,
            -(4.0 * a * a * a + 2.0 * a) / 3.0,
        ];
        for (x, y) in c.iter().zip(want) {
            assert!((x - y).abs() < 1e-14, "{c:?}");
        }
    }

    #[test]
    fn pade_of_exponential() {
        // [1/1] of e^x is (1 + x/2)/(1 − x/2).
        let c = [1.0, 1.0, 0.5];
        let (p, q) = pade(&c, 1).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-15 && (p[1] - 0.5).abs() < 1e-15);
        assert!((q[1] + 0.5).abs() < 1e-15);
    }
}
