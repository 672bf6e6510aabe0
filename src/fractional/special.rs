//! Special functions of fractional calculus (thesis appendix A.1): Gamma, Beta and the
//! two-parameter Mittag-Leffler function E_{α,β}(z) for real and complex z.
//!
//! Gamma and its logarithm come from `libm` (a port of musl's `tgamma`/`lgamma_r`, accurate to a
//! few ulp); this module adds what `libm` leaves to the caller: poles and overflow reported as
//! errors instead of `inf`/`NaN`. The Mittag-Leffler function is evaluated with Garrappa's
//! inverse-Laplace-transform algorithm through the `mittagleffler` crate; see
//! [`mittag_leffler_complex`] for its accuracy and validated domain.

use num_complex::Complex64;

use crate::error::{Error, Result};

/// Largest α accepted by the Mittag-Leffler functions.
///
/// Garrappa's algorithm handles any α > 0, but the number of residues it sums grows like α and
/// E_{α,β} of large α is barely distinguishable from its first series terms; beyond 16 nothing
/// has been validated here.
pub const ALPHA_MAX: f64 = 16.0;

/// Largest |β| accepted by the Mittag-Leffler functions (same reason as [`ALPHA_MAX`]).
pub const BETA_MAX: f64 = 64.0;

/// True if `x` is one of the poles 0, -1, -2, … of Γ.
fn is_gamma_pole(x: f64) -> bool {
    x <= 0.0 && x == x.floor()
}

/// Euler's Gamma function Γ(x) for real x.
///
/// Errors at the poles x = 0, -1, -2, … (naming `x`), for a non-finite x, and where Γ(x)
/// overflows f64 (x > 171.6). Γ of large negative non-integers underflows gracefully to ±0.
pub fn gamma(x: f64) -> Result<f64> {
    if !x.is_finite() {
        return Err(Error::param("x", x, "a finite real number"));
    }
    if is_gamma_pole(x) {
        return Err(Error::param(
            "x",
            x,
            "a real number other than the poles 0, -1, -2, … of Gamma",
        ));
    }
    let g = libm::tgamma(x);
    if !g.is_finite() {
        return Err(Error::numerical(
            "gamma",
            format!("Gamma({x}) overflows f64 (x must be below about 171.6)"),
        ));
    }
    Ok(g)
}

/// 1/Γ(x) for real x: an entire function, zero at the poles of Γ and tending to 0 where Γ
/// overflows, so it never fails on finite input. Used wherever a formula divides by Γ (the
/// differintegral of t^k, the Mittag-Leffler series).
pub fn reciprocal_gamma(x: f64) -> Result<f64> {
    if !x.is_finite() {
        return Err(Error::param("x", x, "a finite real number"));
    }
    if is_gamma_pole(x) {
        return Ok(0.0);
    }
    let g = libm::tgamma(x);
    if g.is_finite() {
        return Ok(1.0 / g);
    }
    // Γ overflowed (x > 171.6): 1/Γ underflows through the logarithm instead.
    let (lg, sign) = libm::lgamma_r(x);
    Ok(f64::from(sign) * (-lg).exp())
}

/// ln|Γ(x)| and the sign of Γ(x) (+1 or -1), for real x; errors at the poles and for non-finite x.
///
/// Finite for all other x, so it serves where Γ itself overflows.
pub fn ln_gamma(x: f64) -> Result<(f64, f64)> {
    if !x.is_finite() {
        return Err(Error::param("x", x, "a finite real number"));
    }
    if is_gamma_pole(x) {
        return Err(Error::param(
            "x",
            x,
            "a real number other than the poles 0, -1, -2, … of Gamma",
        ));
    }
    let (lg, sign) = libm::lgamma_r(x);
    Ok((lg, f64::from(sign)))
}

/// Euler's Beta function B(p, q) = Γ(p)Γ(q)/Γ(p+q) for real p, q (thesis eq A.4).
///
/// Defined where neither p nor q is a pole of Γ; it is 0 where p+q is a pole and p, q are not.
/// Errors (naming `p` or `q`) at the poles, for non-finite arguments, and on overflow. Computed
/// from Γ directly when the factors are representable, through ln Γ otherwise.
pub fn beta(p: f64, q: f64) -> Result<f64> {
    for (name, v) in [("p", p), ("q", q)] {
        if !v.is_finite() {
            return Err(Error::param(name, v, "a finite real number"));
        }
        if is_gamma_pole(v) {
            return Err(Error::param(
                name,
                v,
                "a real number other than the poles 0, -1, -2, … of Gamma",
            ));
        }
    }
    let s = p + q;
    if is_gamma_pole(s) {
        return Ok(0.0);
    }
    let (gp, gq, gs) = (libm::tgamma(p), libm::tgamma(q), libm::tgamma(s));
    let direct = gp * gq / gs;
    if gp.is_finite()
        && gq.is_finite()
        && gs.is_finite()
        && gs != 0.0
        && direct.is_finite()
        && direct != 0.0
    {
        return Ok(direct);
    }
    let (lp, sp) = libm::lgamma_r(p);
    let (lq, sq) = libm::lgamma_r(q);
    let (ls, ss) = libm::lgamma_r(s);
    let value = f64::from(sp * sq * ss) * (lp + lq - ls).exp();
    if !value.is_finite() {
        return Err(Error::numerical(
            "beta",
            format!("B({p}, {q}) overflows f64"),
        ));
    }
    Ok(value)
}

/// Checks the parameters of E_{α,β}: 0 < α ≤ [`ALPHA_MAX`], |β| ≤ [`BETA_MAX`], both finite.
fn check_ml_params(alpha: f64, beta: f64) -> Result<()> {
    if !(alpha.is_finite() && alpha > 0.0 && alpha <= ALPHA_MAX) {
        return Err(Error::param(
            "alpha",
            alpha,
            format!("a finite number in (0, {ALPHA_MAX}]"),
        ));
    }
    if !(beta.is_finite() && beta.abs() <= BETA_MAX) {
        return Err(Error::param(
            "beta",
            beta,
            format!("a finite number in [-{BETA_MAX}, {BETA_MAX}]"),
        ));
    }
    Ok(())
}

/// The two-parameter Mittag-Leffler function E_{α,β}(z) = Σ_k z^k / Γ(αk + β) for complex z
/// (thesis eq A.5).
///
/// Evaluated with Garrappa's algorithm: R. Garrappa, *Numerical evaluation of two and three
/// parameter Mittag-Leffler functions*, SIAM J. Numer. Anal. 53(3), 1350–1369 (2015),
/// doi:10.1137/140971191, as implemented by the `mittagleffler` crate (a port of Garrappa's
/// MATLAB `ml.m`): the inverse Laplace transform of s^(α-β)/(s^α - z) by the trapezoidal rule on
/// an optimal parabolic contour, plus the residues of the poles left of it. The crate also
/// returns closed forms for (α, β) = (1, 1), (2, 1), (4, 1), (1, 2), (2, 2), used here too; its
/// form for (3, 1) is off by a factor 3 in version 0.3.0, so that case is computed here. Where
/// the power series converges fast without cancellation (|z|^(1/α) ≤ 4) it is summed directly,
/// which is more accurate than the contour integral for large α. From |z| =
/// [`ASYMPTOTIC_MIN_ABS_Z`] (1e50) on, where the contour integral underflows to a wrong 0,
/// E_{α,β} (α < 2) is its asymptotic expansion ([`asymptotic`]); for α ≥ 2 such a z is refused.
///
/// Accuracy: ≤ 3e-14 relative against closed forms, erfcx, the series and the recurrence
/// E_{α,β}(z) = 1/Γ(β) + z E_{α,α+β}(z) (`tests/integration/special_functions.rs`). A one-off comparison with
/// the series summed in 60-digit arithmetic (mpmath) on a grid of α ∈ [0.1, 5],
/// β ∈ {−0.7, 0.5, 1, 1.3, 2}, |z| ≤ 40 gave at most 1e-12, at points where the result is
/// about 100 times smaller than its largest series term, and ≤ 1e-13 elsewhere. As for every
/// evaluation of E_{α,β}, where the function is small against its terms (near its zeros, or
/// E_α(−x) for large x) the error is relative to the terms, not to the result.
///
/// Errors: α outside (0, [`ALPHA_MAX`]], β outside [-[`BETA_MAX`], [`BETA_MAX`]], non-finite z
/// (naming `z`), and a result that overflows or that the algorithm could not produce.
pub fn mittag_leffler_complex(alpha: f64, beta: f64, z: Complex64) -> Result<Complex64> {
    check_ml_params(alpha, beta)?;
    if !(z.re.is_finite() && z.im.is_finite()) {
        return Err(Error::param("z", show_z(z), "a finite complex number"));
    }
    let value = if is_crate_e3_case(alpha, beta) {
        Some(e3(z))
    } else if let Some(closed) = mittagleffler::mittag_leffler_special(z, alpha, beta) {
        Some(closed)
    } else if let Some(sum) = series_without_cancellation(alpha, beta, z) {
        Some(sum)
    } else if z.norm() >= ASYMPTOTIC_MIN_ABS_Z {
        if alpha >= 2.0 {
            return Err(Error::param(
                "z",
                show_z(z),
                format!(
                    "|z| below {} for alpha = {alpha} ≥ 2 (beyond it E_{{α,β}} is not evaluated: \
                     the contour integral loses it and its expansion has many exponential branches)",
                    crate::error::Num(ASYMPTOTIC_MIN_ABS_Z)
                ),
            ));
        }
        Some(asymptotic(alpha, beta, z)?)
    } else {
        use mittagleffler::MittagLefflerAlgorithm;
        mittagleffler::GarrappaMittagLeffler::default().evaluate(z, alpha, beta)
    };
    let value = value.ok_or_else(|| {
        Error::numerical(
            "Mittag-Leffler",
            format!("no value for E_{{{alpha},{beta}}}({})", show_z(z)),
        )
    })?;
    if !(value.re.is_finite() && value.im.is_finite()) {
        return Err(Error::numerical(
            "Mittag-Leffler",
            format!("E_{{{alpha},{beta}}}({}) overflows f64", show_z(z)),
        ));
    }
    Ok(value)
}

/// True where `mittagleffler` 0.3.0 takes its closed form for E_{3,1}, which lacks the factor
/// 1/3 (it returns 3·E_3(z); `tests/integration/special_functions.rs` checks the series). Same test
/// (|α − 3| < ε, |β − 1| < ε) as the crate's.
fn is_crate_e3_case(alpha: f64, beta: f64) -> bool {
    (alpha - 3.0).abs() < f64::EPSILON && (beta - 1.0).abs() < f64::EPSILON
}

/// E_3(z) = (e^w + 2 e^(−w/2) cos(√3 w/2)) / 3 with w = z^(1/3) (any cube root gives the same
/// sum over the three roots of unity).
fn e3(z: Complex64) -> Complex64 {
    let w = z.cbrt();
    (w.exp() + 2.0 * (-w / 2.0).exp() * (3f64.sqrt() / 2.0 * w).cos()) / 3.0
}

/// The power series Σ z^k/Γ(αk+β) where it is both short and free of cancellation: |z|^(1/α) ≤ 4
/// (the terms peak near e^(|z|^(1/α))), at most 400 terms, and Σ|terms| ≤ 8·|sum| (at most one
/// digit lost). `None` otherwise, and Garrappa's algorithm is used instead.
///
/// Why: Garrappa's contour integral loses digits where many residues crowd a small |z|, e.g.
/// about 1e-10 for α = 5, β = −0.7 at z = 2 − 15j, where this series is exact to rounding.
fn series_without_cancellation(alpha: f64, beta: f64, z: Complex64) -> Option<Complex64> {
    let r = z.norm();
    if r.powf(1.0 / alpha) > 4.0 {
        return None;
    }
    let mut sum = Complex64::new(0.0, 0.0);
    let mut abs_sum = 0.0;
    let mut zk = Complex64::new(1.0, 0.0);
    for k in 0..400 {
        let arg = alpha * k as f64 + beta;
        let term = zk * reciprocal_gamma(arg).ok()?;
        sum += term;
        abs_sum += term.norm();
        // Past the peak of the terms (Γ's argument beyond the peak position) and negligible.
        if arg > 1.0 && arg > r.powf(1.0 / alpha) && term.norm() <= 1e-17 * sum.norm() {
            return (abs_sum <= 8.0 * sum.norm()).then_some(sum);
        }
        zk *= z;
    }
    None
}

/// A complex argument as messages show it: `re+imj` (as `mlf` reads it), each part by
/// [`crate::error::fmt_num`] (`-1e60+0j`, not 61 digits).
fn show_z(z: Complex64) -> String {
    let sign = if z.im.is_sign_negative() { '-' } else { '+' };
    format!(
        "{}{sign}{}j",
        crate::error::fmt_num(z.re),
        crate::error::fmt_num(z.im.abs())
    )
}

/// From this |z| on, E_{α,β}(z) (0 < α < 2) is its asymptotic expansion ([`asymptotic`]):
/// Garrappa's contour integral (the `mittagleffler` crate) returns 0 for E_{1/2}(−2e154), about
/// 2.8e-155, and for every |z| from about 1e154 on.
pub const ASYMPTOTIC_MIN_ABS_Z: f64 = 1e50;

/// E_{α,β}(z) for 0 < α < 2 and |z| ≥ [`ASYMPTOTIC_MIN_ABS_Z`] by its asymptotic expansion
/// (Podlubny 1999, theorems 1.3 and 1.4; Gorenflo, Kilbas, Mainardi & Rogosin 2014, §4.7):
/// `(1/α) Σ_k w_k^(1−β) e^(w_k) − Σ_{j=1..8} z^(−j)/Γ(β − αj)`, the first sum over the roots
/// `w_k = |z|^(1/α) e^(i(arg z + 2πk)/α)` with `|arg z + 2πk| ≤ απ`. At |z| ≥ 1e50 the
/// remainder, O(|z|^(−9)) of the algebraic part, is far below rounding, and the exponential
/// terms either overflow (the function does: an error), vanish in f64, or are kept.
/// Every quantity is formed from |z| and arg z, so nothing overflows on the way (z^(−1) of
/// |z| = 1e300 is not 1/(z z̄)·z̄).
fn asymptotic(alpha: f64, beta: f64, z: Complex64) -> Result<Complex64> {
    use std::f64::consts::PI;
    let (abs_z, theta) = (z.norm(), z.arg());
    let mut sum = Complex64::new(0.0, 0.0);
    let ln_w = abs_z.ln() / alpha;
    for k in -1i32..=1 {
        let a = theta + 2.0 * PI * f64::from(k);
        if a.abs() > alpha * PI {
            continue;
        }
        let phi = a / alpha;
        // c = (1 − β) ln w + w; the term is e^c / α.
        let w_abs = ln_w.exp();
        let re_c = (1.0 - beta) * ln_w
            + if phi.cos() == 0.0 {
                0.0
            } else {
                w_abs * phi.cos()
            };
        if re_c < -745.0 {
            continue; // below the smallest f64
        }
        if !(w_abs.is_finite() && re_c <= 709.0) {
            return Ok(Complex64::new(f64::INFINITY, 0.0)); // the function overflows
        }
        let im_c = (1.0 - beta) * phi + w_abs * phi.sin();
        sum += Complex64::new(re_c, im_c).exp() / alpha;
    }
    let inv_abs = 1.0 / abs_z;
    for j in 1..=8i32 {
        let r = reciprocal_gamma(beta - alpha * f64::from(j))?;
        if r != 0.0 {
            sum -= Complex64::from_polar(inv_abs.powi(j), -theta * f64::from(j)) * r;
        }
    }
    Ok(sum)
}

/// E_{α,β}(x) for real x: [`mittag_leffler_complex`] on the real axis, where the function is
/// real (the imaginary round-off of the contour integral is dropped).
pub fn mittag_leffler(alpha: f64, beta: f64, x: f64) -> Result<f64> {
    if !x.is_finite() {
        return Err(Error::param("z", x, "a finite real number"));
    }
    Ok(mittag_leffler_complex(alpha, beta, Complex64::new(x, 0.0))?.re)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poles_are_errors_and_reciprocal_is_zero_there() {
        for x in [0.0, -1.0, -7.0] {
            assert!(gamma(x).is_err());
            assert_eq!(reciprocal_gamma(x).unwrap(), 0.0);
        }
        let e = gamma(-2.0).unwrap_err().to_string();
        assert!(e.contains("x = -2"), "{e}");
        assert!(gamma(172.0).is_err());
        // Γ(171.7) overflows f64 but 1/Γ(171.7) is a (subnormal) positive number.
        let r = reciprocal_gamma(171.7).unwrap();
        assert!(
            r > 0.0 && (r - (-libm::lgamma_r(171.7).0).exp()).abs() <= 1e-3 * r,
            "{r}"
        );
        assert_eq!(reciprocal_gamma(200.0).unwrap(), 0.0);
        assert_eq!(beta(1.5, -1.5).unwrap(), 0.0);
        assert!(beta(-1.0, 2.5).unwrap_err().to_string().contains("p = -1"));
    }

    #[test]
    fn ml_parameters_are_checked() {
        let e = mittag_leffler(0.0, 1.0, 1.0).unwrap_err().to_string();
        assert!(e.contains("alpha = 0"), "{e}");
        assert!(
            mittag_leffler(1.0, f64::NAN, 1.0)
                .unwrap_err()
                .to_string()
                .contains("beta")
        );
        assert!(
            mittag_leffler(1.0, 1.0, f64::INFINITY)
                .unwrap_err()
                .to_string()
                .contains("z")
        );
        assert!(mittag_leffler(1.0, 1.0, 1000.0).is_err()); // e^1000 overflows
    }

    #[test]
    fn huge_arguments_follow_the_asymptotic_expansion() {
        // E_{1/2}(−x) = erfcx(x) → 1/(x√π): the contour integral gave 0 for x = 2e154.
        let rel = |a: f64, b: f64| ((a - b) / b).abs();
        for x in [1e50, 2e154, 1e300, 1e308] {
            let v = mittag_leffler(0.5, 1.0, -x).unwrap();
            let want = 1.0 / (x * std::f64::consts::PI.sqrt());
            assert!(v > 0.0 && rel(v, want) < 1e-14, "x {x}: {v} vs {want}");
        }
        // Where both apply (|z| just below and at 1e50), the two evaluations agree.
        for (a, b) in [(0.3, 1.0), (0.9, 1.2), (1.5, 0.7), (1.9, 1.0)] {
            let below = mittag_leffler(a, b, -0.999e50).unwrap();
            let at = mittag_leffler(a, b, -1e50).unwrap();
            assert!(rel(at, below * 0.999) < 1e-9, "{a} {b}: {at} vs {below}");
        }
        // The leading term −z^(−1)/Γ(β − α): E_{0.5,0.5}(−x) starts with z^(−2).
        let v = mittag_leffler(0.8, 2.0, -1e100).unwrap();
        let want = 1e-100 / libm::tgamma(2.0 - 0.8);
        assert!(rel(v, want) < 1e-14, "{v} vs {want}");
        // Growing branches overflow (an error), as E_1(1e60) = e^(1e60) does.
        assert!(mittag_leffler_complex(1.5, 1.0, Complex64::new(0.0, 1e60)).is_err());
        assert!(mittag_leffler(0.7, 1.0, 1e60).is_err());
        // α ≥ 2 beyond 1e50 is refused, naming z (E_2(−x) = cos √x has its closed form).
        let e = mittag_leffler(2.5, 1.0, -1e60).unwrap_err().to_string();
        assert!(e.starts_with("invalid z = "), "{e}");
        assert!(mittag_leffler(2.0, 1.0, -1e60).is_ok());
    }
}
