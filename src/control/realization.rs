//! Each fractional term of a controller as it is realized at a sample period, beside the exact
//! operator it stands for: the integral term's sections against s^λ, the derivative term's
//! against s^μ/(Tf s + 1). A realization is a choice (method, order, band) whose error a
//! tuner must see: Muir N = 5 of s^-0.9 at 1 ms is 29 dB short of s^-0.9 at 0.1 Hz.

use num_complex::Complex64;
use serde::Serialize;

use crate::control::fopid::{derivative_sos, integral_sos};
use crate::control::params::FopidParams;
use crate::error::{Error, Result};

/// Which term of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Term {
    /// Ki s^λ.
    Integral,
    /// Kd s^μ/(Tf s + 1).
    Derivative,
}

/// One frequency of a comparison: the realized and the exact response (gain excluded).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TermPoint {
    pub f_hz: f64,
    pub realized_db: f64,
    pub realized_deg: f64,
    pub exact_db: f64,
    pub exact_deg: f64,
}

/// A realized term against its exact operator.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TermComparison {
    pub term: Term,
    /// λ or μ, the exponent of s.
    pub exponent: f64,
    pub points: Vec<TermPoint>,
    /// The band the worst errors are taken over, Hz.
    pub band_hz: (f64, f64),
    /// Largest |magnitude error| in the band, dB.
    pub worst_db: f64,
    /// Largest |phase error| in the band, degrees.
    pub worst_deg: f64,
}

/// Compares every fractional term of `p` (the integral term always, the derivative term when
/// the structure has one) realized at `ts` with its exact operator at the frequencies `f_hz`
/// (each in (0, Nyquist)); the worst errors are taken over the points inside `band_hz`.
pub fn compare_terms(
    p: &FopidParams,
    ts: f64,
    f_hz: &[f64],
    band_hz: (f64, f64),
) -> Result<Vec<TermComparison>> {
    let nyquist = 0.5 / ts;
    if let Some(&f) = f_hz
        .iter()
        .find(|f| !(f.is_finite() && **f > 0.0 && **f < nyquist))
    {
        return Err(Error::param(
            "frequency (Hz)",
            f,
            format!("a frequency in (0, {nyquist}) Hz, below Nyquist"),
        ));
    }
    if !(band_hz.0 > 0.0 && band_hz.0 < band_hz.1) {
        return Err(Error::param(
            "band (Hz)",
            format!("{band_hz:?}"),
            "0 < low < high",
        ));
    }
    let tf = p.derivative_filter;
    let mut out = vec![compare(
        Term::Integral,
        p.lambda,
        |w| integral_sos(p, ts).map(|s| s.freq_response(w)),
        |jw| jw.powf(p.lambda),
        f_hz,
        band_hz,
    )?];
    if p.structure.has_derivative() {
        let sos = derivative_sos(p, ts)?;
        if let Some(sos) = sos {
            out.push(compare(
                Term::Derivative,
                p.mu,
                |w| Ok(sos.freq_response(w)),
                |jw| jw.powf(p.mu) / (jw * tf + 1.0),
                f_hz,
                band_hz,
            )?);
        }
    }
    Ok(out)
}

fn compare(
    term: Term,
    exponent: f64,
    realized: impl Fn(f64) -> Result<Complex64>,
    exact: impl Fn(Complex64) -> Complex64,
    f_hz: &[f64],
    band_hz: (f64, f64),
) -> Result<TermComparison> {
    let db = |h: Complex64| 20.0 * h.norm().log10();
    let mut points = Vec::with_capacity(f_hz.len());
    let (mut worst_db, mut worst_deg) = (0.0f64, 0.0f64);
    for &f in f_hz {
        let w = 2.0 * std::f64::consts::PI * f;
        let (r, e) = (realized(w)?, exact(Complex64::new(0.0, w)));
        points.push(TermPoint {
            f_hz: f,
            realized_db: db(r),
            realized_deg: r.arg().to_degrees(),
            exact_db: db(e),
            exact_deg: e.arg().to_degrees(),
        });
        if (band_hz.0..=band_hz.1).contains(&f) {
            // The ratio's argument is the phase error without wrapping trouble.
            worst_db = worst_db.max(db(r / e).abs());
            worst_deg = worst_deg.max((r / e).arg().to_degrees().abs());
        }
    }
    Ok(TermComparison {
        term,
        exponent,
        points,
        band_hz,
        worst_db,
        worst_deg,
    })
}

/// `n` frequencies spaced evenly in log from `lo` to `hi` Hz.
pub fn log_frequencies(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    let last = n.max(2) - 1;
    (0..n)
        .map(|k| match k {
            // The ends exactly, so a band check at them holds.
            0 => lo,
            k if k == last => hi,
            k => (a + (b - a) * k as f64 / last as f64).exp(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::params::FopidParams;

    #[test]
    fn muir_n5_of_s_minus_0_9_is_as_short_as_domain_md_says() {
        // DOMAIN.md: about −29 dB at 0.1 Hz and −11 dB at 1 Hz against exact s^-0.9.
        let p = FopidParams::pi_lambda(0.6, 20.0, -0.9);
        let c = compare_terms(&p, 1e-3, &[0.1, 1.0], (0.1, 1.0)).unwrap();
        assert_eq!(c.len(), 1);
        let err = |pt: &TermPoint| pt.realized_db - pt.exact_db;
        let (at_01, at_1) = (err(&c[0].points[0]), err(&c[0].points[1]));
        assert!((at_01 + 29.0).abs() < 1.0, "{at_01} dB at 0.1 Hz");
        assert!((at_1 + 11.0).abs() < 1.0, "{at_1} dB at 1 Hz");
        assert!((c[0].worst_db - at_01.abs()).abs() < 1e-12);
        // The exact operator is s^-0.9 itself: −90·0.9 degrees, 20·0.9·log10(1/ω) dB.
        let w = 2.0 * std::f64::consts::PI;
        assert!((c[0].points[1].exact_deg + 81.0).abs() < 1e-9);
        assert!((c[0].points[1].exact_db + 18.0 * w.log10()).abs() < 1e-9);
    }

    #[test]
    fn oustaloup_over_0_01_to_500_hz_follows_s_lambda_where_the_loop_acts() {
        use crate::fractional::approx::Method;
        let two_pi = 2.0 * std::f64::consts::PI;
        let mut p = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
        p.integral.method = Method::Oustaloup;
        p.integral.band = Some((two_pi * 0.01, two_pi * 500.0));
        let f = log_frequencies(0.1, 100.0, 61);
        let ora = compare_terms(&p, 1e-3, &f, (0.1, 100.0)).unwrap();
        let muir = compare_terms(
            &FopidParams::pi_lambda(0.6395, 19.6296, -0.9799),
            1e-3,
            &f,
            (0.1, 100.0),
        )
        .unwrap();
        println!(
            "s^-0.9799 over 0.1–100 Hz at 1 ms: ORA N=5 {:.3} dB / {:.2}°, Muir N=5 {:.2} dB / {:.1}°",
            ora[0].worst_db, ora[0].worst_deg, muir[0].worst_db, muir[0].worst_deg
        );
        // docs/controller.md quotes these to their printed digits: ORA 0.11 dB / 11.4° (at
        // 100 Hz, the band's top warped towards Nyquist; 5.6° at 0.1 Hz, a decade above the
        // band's bottom; under 1° in between), Muir 19.5 dB / 82.9°.
        let printed = |x: f64, decimals: usize| format!("{x:.decimals$}");
        assert_eq!(
            (printed(ora[0].worst_db, 2), printed(ora[0].worst_deg, 1)),
            ("0.11".to_string(), "11.4".to_string()),
            "ORA"
        );
        assert_eq!(
            (printed(muir[0].worst_db, 1), printed(muir[0].worst_deg, 1)),
            ("19.5".to_string(), "82.9".to_string()),
            "Muir"
        );
        let mid = ora[0]
            .points
            .iter()
            .filter(|q| (0.8..=6.4).contains(&q.f_hz));
        for q in mid {
            assert!((q.realized_deg - q.exact_deg).abs() < 1.0, "{q:?}");
        }
    }

    #[test]
    fn a_derivative_term_is_compared_with_its_filter_and_bad_input_is_refused() {
        let mut p = FopidParams::pi_lambda_d_mu(0.6, 20.0, -0.9, 0.01, 0.5);
        p.derivative_filter = 1e-3;
        let f = log_frequencies(0.1, 100.0, 31);
        let c = compare_terms(&p, 1e-3, &f, (1.0, 10.0)).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!(c[1].term, Term::Derivative);
        // At 1 Hz the filter is transparent: exact ≈ s^0.5, +45°.
        let at_1 = c[1]
            .points
            .iter()
            .find(|p| (p.f_hz - 1.0).abs() < 1e-9)
            .unwrap();
        assert!((at_1.exact_deg - 45.0).abs() < 0.5, "{}", at_1.exact_deg);
        assert!(c[1].worst_db.is_finite() && c[1].worst_deg.is_finite());
        assert!(compare_terms(&p, 1e-3, &[600.0], (1.0, 10.0)).is_err());
        assert!(compare_terms(&p, 1e-3, &[1.0], (10.0, 1.0)).is_err());
        let f = log_frequencies(0.01, 100.0, 5);
        assert!((f[2] - 1.0).abs() < 1e-12);
        assert_eq!((f[0], f[4]), (0.01, 100.0));
    }
}
