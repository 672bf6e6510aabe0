//! Oustaloup's recursive approximation (ORA, thesis 3.70–3.71) and Xue's refined
//! ("modified") Oustaloup filter, both continuous and band-limited to [ωb, ωh] rad/s.
//!
//! ORA: `s^α ≈ K Π_{k=−N}^{N} (s + ω'_k)/(s + ω_k)`, `K = ω_h^α`, zeros
//! `ω'_k = ωb (ωh/ωb)^{(k + N + (1 − α)/2)/(2N + 1)}`, poles
//! `ω_k = ωb (ωh/ωb)^{(k + N + (1 + α)/2)/(2N + 1)}`. This is the standard form (Oustaloup
//! et al. 2000; Xue & Chen); it reproduces the thesis's eq 5.1 digit for digit. The thesis's
//! eq 3.70 prints zero and pole exponents the other way round (its chapter-3 convention is
//! s^-λ), which would not reproduce eq 5.1.
//!
//! Refined Oustaloup (D. Xue, C. Zhao, Y. Q. Chen, "A modified approximation method of
//! fractional order system", Proc. IEEE ICMA 2006; also Xue, *Fractional-Order Control
//! Systems*, De Gruyter 2017, §3.4): for 0 < α < 1
//! `s^α ≈ (dωh/b)^α · (d s² + b ωh s)/(d(1 − α) s² + b ωh s + d α) · Π (s + ω'_k)/(s + ω_k)`
//! with the same ω'_k, ω_k and the customary b = 10, d = 9 (as in FOMCON's `new_fod`). Mid band
//! the extra factor is ≈ 1, so the published gain leaves the filter (d/b)^α below the ORA, an
//! offset of 20α·log10(0.9) ≈ −0.92α dB that we keep (it is the published filter) and document.
//!
//! Both are built root by root; no polynomial is ever expanded, so N = 10 (21 pairs over many
//! decades) is as well conditioned as N = 2.

use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::lti::{Domain, Zpk};

/// b of the refined Oustaloup filter (Xue et al. 2006).
pub const REFINED_B: f64 = 10.0;
/// d of the refined Oustaloup filter (Xue et al. 2006).
pub const REFINED_D: f64 = 9.0;

fn check_band(alpha: f64, wb: f64, wh: f64, lo: f64, hi: f64) -> Result<()> {
    if !(alpha.is_finite() && alpha >= lo && alpha <= hi) {
        return Err(Error::param(
            "alpha (fractional part)",
            alpha,
            format!("a number in [{lo}, {hi}]"),
        ));
    }
    crate::error::check_positive("wb", wb)?;
    if !(wh.is_finite() && wh > wb) {
        return Err(Error::param(
            "wh",
            wh,
            format!("a finite frequency above wb = {wb} rad/s"),
        ));
    }
    Ok(())
}

/// Zero and pole corner frequencies ω'_k, ω_k (rad/s), k = −N..=N.
fn corners(alpha: f64, n: usize, wb: f64, wh: f64) -> (Vec<f64>, Vec<f64>) {
    let ratio = wh / wb;
    let m = (2 * n + 1) as f64;
    let at = |k: usize, shift: f64| wb * ratio.powf((k as f64 + shift) / m);
    let zeros = (0..=2 * n).map(|k| at(k, 0.5 * (1.0 - alpha))).collect();
    let poles = (0..=2 * n).map(|k| at(k, 0.5 * (1.0 + alpha))).collect();
    (zeros, poles)
}

/// ORA of `s^alpha`, |alpha| ≤ 1, with 2N+1 zero/pole pairs in [wb, wh] rad/s (continuous).
pub fn oustaloup(alpha: f64, n: usize, wb: f64, wh: f64) -> Result<Zpk> {
    check_band(alpha, wb, wh, -1.0, 1.0)?;
    let (z, p) = corners(alpha, n, wb, wh);
    let re = |w: Vec<f64>| w.into_iter().map(|w| Complex64::new(-w, 0.0)).collect();
    Zpk::new(re(z), re(p), wh.powf(alpha), Domain::Continuous)
}

/// Xue's refined Oustaloup filter of `s^alpha`, 0 ≤ alpha < 1 (b = 10, d = 9), continuous.
/// It has a zero at s = 0, which cancels the integrator of the split `s^α = s^-1 s^(α+1)`.
pub fn refined_oustaloup(alpha: f64, n: usize, wb: f64, wh: f64) -> Result<Zpk> {
    check_band(alpha, wb, wh, 0.0, 1.0)?;
    if alpha >= 1.0 {
        return Err(Error::param(
            "alpha (fractional part)",
            alpha,
            "a number in [0, 1)",
        ));
    }
    if alpha == 0.0 {
        return Ok(Zpk::gain_only(1.0, Domain::Continuous));
    }
    let (b, d) = (REFINED_B, REFINED_D);
    let (z, p) = corners(alpha, n, wb, wh);
    let mut zeros: Vec<Complex64> = z.into_iter().map(|w| Complex64::new(-w, 0.0)).collect();
    let mut poles: Vec<Complex64> = p.into_iter().map(|w| Complex64::new(-w, 0.0)).collect();
    // (d s² + b ωh s): zeros 0 and −b ωh/d.
    zeros.push(Complex64::new(0.0, 0.0));
    zeros.push(Complex64::new(-b * wh / d, 0.0));
    // d(1−α) s² + b ωh s + d α: two negative real roots for 0 < α < 1 (discriminant > 0).
    let (a2, a1, a0) = (d * (1.0 - alpha), b * wh, d * alpha);
    let disc = (a1 * a1 - 4.0 * a2 * a0).sqrt();
    // Stable quadratic formula: q = −(a1 + disc)/2, roots q/a2 and a0/q.
    let q = -0.5 * (a1 + disc);
    poles.push(Complex64::new(q / a2, 0.0));
    poles.push(Complex64::new(a0 / q, 0.0));
    // Leading coefficients: d (numerator) over d(1−α) (denominator).
    let gain = (d * wh / b).powf(alpha) * d / a2;
    Zpk::new(zeros, poles, gain, Domain::Continuous)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mid_band_response_is_close_and_corners_interlace() {
        // Band edges 4 decades away and 2 pairs per decade: at √(ωb ωh) the error is below
        // 0.05 dB / 0.2° (with the edges only 2 decades away it is ≈ 0.8° at α = −0.7).
        for alpha in [-0.7, 0.3, 0.9] {
            let h = oustaloup(alpha, 8, 1e-4, 1e4).unwrap();
            let r = h.freq_response(1.0);
            assert!(
                (r.arg().to_degrees() - 90.0 * alpha).abs() < 0.2,
                "{alpha}: {r}"
            );
            assert!(
                (20.0 * r.norm().log10()).abs() < 0.05,
                "{alpha}: {}",
                r.norm()
            );
            assert!(h.is_stable() && h.is_minimum_phase());
            // Zero k lies between poles k−1 and k (α > 0) or k and k+1 (α < 0): sorted by
            // corner frequency, zeros and poles alternate, a zero first when α > 0.
            let corners = |v: &[Complex64]| {
                let mut w: Vec<f64> = v.iter().map(|r| -r.re).collect();
                w.sort_by(f64::total_cmp);
                w
            };
            let (z, p) = (corners(&h.zeros), corners(&h.poles));
            assert_eq!((z.len(), p.len()), (17, 17));
            for k in 0..z.len() {
                if alpha > 0.0 {
                    assert!(z[k] < p[k], "{alpha}: zero {k} {} ≥ pole {}", z[k], p[k]);
                    assert!(
                        k == 0 || p[k - 1] < z[k],
                        "{alpha}: pole {} ≥ zero {k}",
                        p[k - 1]
                    );
                } else {
                    assert!(p[k] < z[k], "{alpha}: pole {k} {} ≥ zero {}", p[k], z[k]);
                    assert!(
                        k + 1 == p.len() || z[k] < p[k + 1],
                        "{alpha}: zero {k} ≥ next pole"
                    );
                }
            }
        }
    }

    #[test]
    fn refined_filter_mid_band_carries_the_published_gain_offset() {
        // Mid band the extra factor is ≈ 1, so the filter is (d/b)^α times the ORA: the
        // published gain (dωh/b)^α leaves a 20α·log10(0.9) dB offset (measured and documented).
        let alpha = 0.5;
        let h = refined_oustaloup(alpha, 5, 1e-3, 1e3).unwrap();
        let o = oustaloup(alpha, 5, 1e-3, 1e3).unwrap();
        let ratio = h.freq_response(1.0) / o.freq_response(1.0);
        assert!((ratio.norm() - 0.9f64.powf(alpha)).abs() < 1e-3, "{ratio}");
        assert!(ratio.arg().abs() < 1e-3);
        assert!(h.is_stable());
    }
}
