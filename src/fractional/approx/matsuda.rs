//! Matsuda's method (thesis eq 3.76–3.79; Matsuda & Fujii 1993): the continued fraction that
//! interpolates `s^β` at 2N + 1 logarithmically spaced real points s₀ … s₂ₙ in [ωb, ωh],
//! `H(s) = a₀ + (s − s₀)/(a₁ + (s − s₁)/(a₂ + …))`, `a_i = v_i(s_i)`,
//! `v₀ = s^β`, `v_{i+1}(s) = (s − s_i)/(v_i(s) − a_i)` (Thiele's inverse differences), giving a
//! rational function of degree N over N.
//!
//! Computed in u = s/√(ωb ωh), where the points are symmetric about 1, so the polynomial
//! coefficients stay well scaled; |β| ≤ 1.

use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::lti::poly::add;
use crate::lti::{Domain, Zpk, poly};

/// Matsuda's approximation of `s^beta`, |β| ≤ 1, of degree `n` over `n` (continuous).
pub fn matsuda(beta: f64, n: usize, wb: f64, wh: f64) -> Result<Zpk> {
    if !(beta.is_finite() && beta.abs() <= 1.0) {
        return Err(Error::param(
            "alpha (fractional part)",
            beta,
            "a number in [-1, 1]",
        ));
    }
    super::check_band(wb, wh)?;
    if beta.abs() == 1.0 {
        // s^±1 is rational: the interpolating fraction terminates and is exact.
        let origin = vec![Complex64::new(0.0, 0.0)];
        let (z, p) = if beta > 0.0 {
            (origin, vec![])
        } else {
            (vec![], origin)
        };
        return Zpk::new(z, p, 1.0, Domain::Continuous);
    }
    let wc = (wb * wh).sqrt();
    let half = (wh / wb).sqrt();
    let m = 2 * n + 1;
    let u: Vec<f64> = (0..m)
        .map(|k| half.powf(2.0 * k as f64 / (m - 1) as f64 - 1.0))
        .collect();
    // Inverse differences.
    let mut v: Vec<f64> = u.iter().map(|x| x.powf(beta)).collect();
    let mut a = Vec::with_capacity(m);
    for i in 0..m {
        a.push(v[i]);
        for k in i + 1..m {
            v[k] = (u[k] - u[i]) / (v[k] - a[i]);
        }
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(Error::numerical(
            "matsuda",
            "inverse differences diverged: lower the order",
        ));
    }
    // Backward evaluation as polynomials: R = a_K; R ← a_i + (u − u_i)/R.
    let (mut p, mut q) = (vec![a[m - 1]], vec![1.0]);
    for i in (0..m - 1).rev() {
        let lin = [1.0, -u[i]];
        let new_p = add(
            &p.iter().map(|c| c * a[i]).collect::<Vec<_>>(),
            &poly::mul(&lin, &q),
        );
        q = p;
        p = new_p;
    }
    let lead = |v: &[f64]| poly::trim_leading(v, 0.0).first().copied().unwrap_or(1.0);
    let to_s = |r: Complex64| r * wc;
    let zeros: Vec<Complex64> = poly::roots(&p).into_iter().map(to_s).collect();
    let poles: Vec<Complex64> = poly::roots(&q).into_iter().map(to_s).collect();
    let gain =
        lead(&p) / lead(&q) * wc.powi(poles.len() as i32 - zeros.len() as i32) * wc.powf(beta);
    Zpk::new(zeros, poles, gain, Domain::Continuous)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_at_its_points() {
        let (wb, wh, n, beta) = (1e-2, 1e2, 3, -0.6);
        let h = matsuda(beta, n, wb, wh).unwrap();
        // The real points s_k: H(s_k) = s_k^β exactly (up to rounding).
        for k in 0..=2 * n {
            let s = wb * (wh / wb).powf(k as f64 / (2 * n) as f64);
            let got = h.eval(Complex64::new(s, 0.0));
            assert!((got.re / s.powf(beta) - 1.0).abs() < 1e-9, "k={k}: {got}");
        }
        assert_eq!(h.poles.len(), n);
        assert!(h.is_stable() && h.is_minimum_phase());
    }
}
