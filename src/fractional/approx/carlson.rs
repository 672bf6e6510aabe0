//! Carlson's iteration (thesis eq 3.68) for `s^β`, β = ±1/q (q a positive integer), as a
//! continuous rational function centred on ω_c = √(ωb ωh).
//!
//! The iteration is Halley's method for `H^q = G` applied to rational functions (Carlson &
//! Halijak 1964):
//! `H_i = H_{i−1} [(q − 1) H_{i−1}^q + (q + 1) G] / [(q + 1) H_{i−1}^q + (q − 1) G]`, H₀ = 1.
//! The thesis writes the coefficients as (q ∓ m) with m = q/2 and H² for H^q, which is this
//! formula for q = 2 only (for any other q it still converges to G^(1/2)); we use the general
//! form. G = s/ω_c, so the approximation is exact at ω_c and widens with each iteration; the
//! band only fixes ω_c. The degree grows as d ← (q + 1)d + 1 (q = 2: 1, 4, 13), so the order
//! (number of iterations) is limited to keep the degree ≤ [`CARLSON_MAX_DEGREE`].
//!
//! Only β = ±1/q is reachable (that is the method); other α are refused with an error that
//! says so. β = −1/q is the reciprocal of the β = +1/q result.

use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::lti::poly::add;
use crate::lti::{Domain, Zpk, poly};

/// Highest degree Carlson's iteration may reach (root finding stays accurate below it).
pub const CARLSON_MAX_DEGREE: usize = 15;

/// Largest q of β = ±1/q: a second iteration reaches degree q + 2 ≤ [`CARLSON_MAX_DEGREE`].
/// Bounding q also bounds the work (each iteration raises H to the power q: with α = 1e-300,
/// q = 1e300, it never ended).
pub const CARLSON_MAX_Q: usize = CARLSON_MAX_DEGREE - 2;

/// Carlson's approximation of `s^beta` (β = ±1/q, |β| ≤ 1) after `n` iterations, centred on
/// √(wb·wh) rad/s.
pub fn carlson(beta: f64, n: usize, wb: f64, wh: f64) -> Result<Zpk> {
    let q_real = 1.0 / beta.abs();
    let q = q_real.round();
    let allowed = format!(
        "for carlson, an integer plus or minus 1/q with q = 1, 2, …, {CARLSON_MAX_Q}: e.g. ±0.5, \
         ±1/3, 1.25"
    );
    if !(beta.is_finite() && beta != 0.0 && q >= 1.0 && (q_real - q).abs() < 1e-9 * q) {
        return Err(Error::param("alpha", beta, allowed));
    }
    if q > CARLSON_MAX_Q as f64 {
        return Err(Error::param(
            "alpha",
            beta,
            format!("{allowed} (this alpha needs q = 1/|alpha| > {CARLSON_MAX_Q})"),
        ));
    }
    super::check_band(wb, wh)?;
    let q = q as usize;
    let wc = (wb * wh).sqrt();
    // Degree after n iterations.
    let mut deg = 0usize;
    for i in 0..n {
        deg = (q + 1) * deg + 1;
        if deg > CARLSON_MAX_DEGREE {
            return Err(Error::param(
                "order",
                n,
                format!("at most {i} for carlson with q = {q} (degree ≤ {CARLSON_MAX_DEGREE})"),
            ));
        }
    }
    // H = P/Q in u = s/ω_c (descending coefficients), with roots kept per factor.
    let (mut p, mut qq) = (vec![1.0], vec![1.0]);
    let (mut zeros, mut poles): (Vec<Complex64>, Vec<Complex64>) = (Vec::new(), Vec::new());
    let (qm, qp) = ((q - 1) as f64, (q + 1) as f64);
    for _ in 0..n {
        let (pq, qq_q) = (pow(&p, q), pow(&qq, q));
        let u_qq = poly::mul(&[1.0, 0.0], &qq_q);
        let f_num = add(&scale(&pq, qm), &scale(&u_qq, qp));
        let f_den = add(&scale(&pq, qp), &scale(&u_qq, qm));
        zeros.extend(poly::roots(&f_num));
        poles.extend(poly::roots(&f_den));
        p = poly::mul(&p, &f_num);
        qq = poly::mul(&qq, &f_den);
    }
    let lead = |v: &[f64]| poly::trim_leading(v, 0.0).first().copied().unwrap_or(1.0);
    let gain_u = lead(&p) / lead(&qq);
    // Back to s: (u − r) = (s − r ω_c)/ω_c; the 1/ω_c factors give ω_c^(#poles − #zeros).
    let to_s = |r: &Complex64| r * wc;
    let mut zs: Vec<Complex64> = zeros.iter().map(to_s).collect();
    let mut ps: Vec<Complex64> = poles.iter().map(to_s).collect();
    let mut gain = gain_u * wc.powi(ps.len() as i32 - zs.len() as i32) * wc.powf(1.0 / q as f64);
    if beta < 0.0 {
        std::mem::swap(&mut zs, &mut ps);
        gain = 1.0 / gain;
    }
    // Imaginary parts are rounding residue: all roots of Carlson's iterates are real.
    let real = |v: Vec<Complex64>| v.into_iter().map(|r| Complex64::new(r.re, 0.0)).collect();
    Zpk::new(real(zs), real(ps), gain, Domain::Continuous)
}

fn pow(p: &[f64], k: usize) -> Vec<f64> {
    (0..k).fold(vec![1.0], |acc, _| poly::mul(&acc, p))
}

fn scale(p: &[f64], c: f64) -> Vec<f64> {
    p.iter().map(|x| x * c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_iteration_for_sqrt_is_the_classic() {
        // H₂ for √u: (9u⁴ + 84u³ + 126u² + 36u + 1)/(u⁴ + 36u³ + 126u² + 84u + 9) (ω_c = 1).
        let h = carlson(0.5, 2, 0.1, 10.0).unwrap();
        let (num, den) = h.to_tf();
        let want_n = [9.0, 84.0, 126.0, 36.0, 1.0];
        let want_d = [1.0, 36.0, 126.0, 84.0, 9.0];
        for (x, y) in num.iter().zip(want_n) {
            assert!((x - y).abs() < 1e-9, "{num:?}");
        }
        for (x, y) in den.iter().zip(want_d) {
            assert!((x - y).abs() < 1e-9, "{den:?}");
        }
        assert!(carlson(0.4, 2, 0.1, 10.0).is_err());
        assert!(carlson(0.5, 4, 0.1, 10.0).is_err());
    }

    #[test]
    fn tiny_beta_is_refused_at_once() {
        // 1/q with q = 1e300 ran forever (H raised to the power q).
        for beta in [1e-300, -1e-9, 1.0 / 14.0] {
            let e = carlson(beta, 1, 0.1, 10.0).unwrap_err().to_string();
            assert!(e.starts_with("invalid alpha = "), "{e}");
            assert!(e.contains("q = 1, 2, …, 13"), "{e}");
        }
        assert_eq!(
            carlson(1e-300, 1, 0.1, 10.0).unwrap_err().to_string(),
            "invalid alpha = 1e-300: allowed for carlson, an integer plus or minus 1/q with q = \
             1, 2, …, 13: e.g. ±0.5, ±1/3, 1.25 (this alpha needs q = 1/|alpha| > 13)"
        );
        assert!(carlson(1.0 / 13.0, 1, 0.1, 10.0).is_ok());
    }
}
