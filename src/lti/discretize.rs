//! Discretization of continuous transfer functions: Tustin (bilinear) with and without
//! frequency prewarping, zero-order hold (exact, through the state space) and matched
//! pole-zero. Each maps a continuous [`Zpk`] to a discrete one; nothing expands polynomials.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};
use crate::lti::poly;
use crate::lti::ss::StateSpace;
use crate::lti::zpk::{Domain, Zpk};

/// A discretization rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "kebab-case")]
pub enum Discretization {
    /// Bilinear s = (2/T)(z−1)/(z+1).
    Tustin,
    /// Bilinear with the response matched exactly at `w` rad/s: s = (w / tan(wT/2))(z−1)/(z+1).
    TustinPrewarp { w: f64 },
    /// Zero-order hold on the input (exact for piecewise-constant inputs).
    Zoh,
    /// Matched pole-zero: z = e^{sT} for poles and finite zeros, zeros at infinity to z = −1,
    /// gain matched at low frequency.
    Matched,
}

impl Discretization {
    /// The rule's name as the CLI spells it.
    pub fn name(&self) -> &'static str {
        match self {
            Discretization::Tustin => "tustin",
            Discretization::TustinPrewarp { .. } => "tustin-prewarp",
            Discretization::Zoh => "zoh",
            Discretization::Matched => "matched",
        }
    }
}

/// Discretizes a continuous zpk at sample period `ts` by `rule`.
pub fn discretize(h: &Zpk, ts: f64, rule: Discretization) -> Result<Zpk> {
    check_positive("ts", ts)?;
    if h.domain != Domain::Continuous {
        return Err(Error::param(
            "domain",
            "discrete",
            "a continuous system to discretize",
        ));
    }
    match rule {
        Discretization::Tustin => bilinear(h, ts, 2.0 / ts),
        Discretization::TustinPrewarp { w } => {
            check_positive("prewarp frequency", w)?;
            if w * ts >= PI {
                return Err(Error::param(
                    "prewarp frequency",
                    w,
                    format!("below the Nyquist frequency {:.6} rad/s", PI / ts),
                ));
            }
            bilinear(h, ts, w / (w * ts / 2.0).tan())
        }
        Discretization::Zoh => zoh(h, ts),
        Discretization::Matched => matched(h, ts),
    }
}

/// Bilinear map with s = c (z−1)/(z+1). Each factor (s − a) becomes (c − a)(z − (c+a)/(c−a))/(z+1).
fn bilinear(h: &Zpk, ts: f64, c: f64) -> Result<Zpk> {
    let cc = Complex64::new(c, 0.0);
    let map = |a: &Complex64| (cc + a) / (cc - a);
    if let Some(p) = h
        .poles
        .iter()
        .chain(h.zeros.iter())
        .find(|a| (cc - *a).norm() < 1e-12 * c)
    {
        return Err(Error::numerical(
            "bilinear discretization",
            format!("root {p} maps to infinity (s = 2/T)"),
        ));
    }
    let ratio = crate::lti::zpk::root_ratio(cc, &h.zeros, &h.poles);
    let mut zeros: Vec<Complex64> = h.zeros.iter().map(map).collect();
    let poles: Vec<Complex64> = h.poles.iter().map(map).collect();
    // Each pole factor also leaves a 1/(z+1) that a zero factor's (z+1) cancels: the excess
    // (relative degree) becomes zeros at z = −1; an improper system gets poles there instead.
    let extra = h.relative_degree();
    let mut poles = poles;
    for _ in 0..extra.max(0) {
        zeros.push(Complex64::new(-1.0, 0.0));
    }
    for _ in 0..(-extra).max(0) {
        poles.push(Complex64::new(-1.0, 0.0));
    }
    Zpk::new(zeros, poles, h.gain * ratio.re, Domain::Discrete { ts })
}

/// Matched pole-zero mapping.
fn matched(h: &Zpk, ts: f64) -> Result<Zpk> {
    let map = |a: &Complex64| (a * ts).exp();
    let mut zeros: Vec<Complex64> = h.zeros.iter().map(map).collect();
    let poles: Vec<Complex64> = h.poles.iter().map(map).collect();
    for _ in 0..h.relative_degree().max(0) {
        zeros.push(Complex64::new(-1.0, 0.0));
    }
    let mut d = Zpk::new(zeros, poles, 1.0, Domain::Discrete { ts })?;
    // Match the gain at DC, or (if a root sits at s = 0) at a frequency a decade below Nyquist.
    let w_ref = if h
        .zeros
        .iter()
        .chain(h.poles.iter())
        .any(|r| r.norm() < 1e-12)
    {
        0.1 * PI / ts
    } else {
        0.0
    };
    let (hc, hd) = (h.freq_response(w_ref), d.freq_response(w_ref));
    if !(hc.norm().is_finite() && hd.norm() > 0.0 && hd.norm().is_finite()) {
        return Err(Error::numerical(
            "matched discretization",
            "gain cannot be matched at the reference frequency",
        ));
    }
    d.gain = hc.norm() / hd.norm() * if (hc / hd).re < 0.0 { -1.0 } else { 1.0 };
    Ok(d)
}

/// Exact ZOH through the state space. Discrete poles are e^{pT} exactly. The zeros are the
/// invariant zeros of the discrete state space, as eigenvalues (never polynomial roots, which
/// are hopeless for the clustered poles near z = 1 of a wide-band realization):
/// - D ≠ 0: the eigenvalues of A − B C / D, gain D;
/// - relative degree 1 (CB ≠ 0, the generic case of a strictly proper system under ZOH): the
///   zero dynamics x⁺ = (I − B (CB)⁻¹ C) A x on ker C; their matrix has one extra eigenvalue 0
///   from the quotient, which is dropped; gain CB.
/// - otherwise the numerator is recovered by evaluating H(z)·D(z) at n+1 points on the unit
///   circle and an inverse DFT.
fn zoh(h: &Zpk, ts: f64) -> Result<Zpk> {
    if h.relative_degree() < 0 {
        return Err(Error::param(
            "system",
            "improper",
            "a proper system for ZOH discretization",
        ));
    }
    let ssd = StateSpace::from_zpk(h)?.zoh(ts)?;
    let poles: Vec<Complex64> = h.poles.iter().map(|p| (p * ts).exp()).collect();
    let n = ssd.order();
    let domain = Domain::Discrete { ts };
    if n == 0 {
        return Ok(Zpk {
            zeros: Vec::new(),
            poles,
            gain: ssd.d,
            domain,
        });
    }
    let scale = ssd.b.norm() * ssd.c.norm();
    let cb = ssd.c.dot(&ssd.b);
    if ssd.d.abs() > 1e-12 * scale.max(1e-300) {
        let m = &ssd.a - &ssd.b * ssd.c.transpose() / ssd.d;
        return Zpk::new(eigenvalues(&m), poles, ssd.d, domain);
    }
    if cb.abs() > 1e-9 * scale {
        let p = nalgebra::DMatrix::<f64>::identity(n, n) - &ssd.b * ssd.c.transpose() / cb;
        let mut zeros = eigenvalues(&(p * &ssd.a));
        if let Some(i) =
            (0..zeros.len()).min_by(|&i, &j| zeros[i].norm().total_cmp(&zeros[j].norm()))
        {
            zeros.swap_remove(i);
        }
        return Zpk::new(zeros, poles, cb, domain);
    }
    zoh_by_dft(&ssd, poles, ts)
}

/// Eigenvalues of a real matrix, with conjugate pairs made exact (so `Zpk::new` accepts them).
fn eigenvalues(m: &nalgebra::DMatrix<f64>) -> Vec<Complex64> {
    let mut ev: Vec<Complex64> = m.complex_eigenvalues().iter().copied().collect();
    for z in &mut ev {
        if z.im.abs() <= 1e-12 * (1.0 + z.norm()) {
            z.im = 0.0;
        }
    }
    ev
}

/// The numerator of a ZOH system with relative degree > 1, by an inverse DFT of H(z)·D(z) on
/// the unit circle (offset by half a step to avoid poles at z = 1).
fn zoh_by_dft(ssd: &StateSpace, poles: Vec<Complex64>, ts: f64) -> Result<Zpk> {
    let n = poles.len();
    let m = n + 1;
    let mut values = Vec::with_capacity(m);
    for k in 0..m {
        let theta = 2.0 * PI * (k as f64 + 0.5) / m as f64;
        let z = Complex64::from_polar(1.0, theta);
        let dz: Complex64 = poles.iter().map(|p| z - p).product();
        values.push((theta, ssd.eval(z)? * dz));
    }
    // Ascending coefficients c_j = (1/m) Σ_k N(z_k) e^{-ijθ_k}.
    let mut desc: Vec<f64> = (0..m)
        .map(|j| {
            values
                .iter()
                .map(|(t, v)| v * Complex64::from_polar(1.0, -(j as f64) * t))
                .sum::<Complex64>()
                .re
                / m as f64
        })
        .collect();
    desc.reverse();
    let scale = desc.iter().fold(0.0f64, |a, c| a.max(c.abs()));
    let num = poly::trim_leading(&desc, 1e-11);
    if num.is_empty() || scale == 0.0 {
        return Ok(Zpk {
            zeros: Vec::new(),
            poles,
            gain: 0.0,
            domain: Domain::Discrete { ts },
        });
    }
    Zpk::new(poly::roots(num), poles, num[0], Domain::Discrete { ts })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn tustin_integrator_is_trapezoid() {
        // 1/s → (T/2)(z+1)/(z−1)
        let h = Zpk::new(vec![], vec![c(0.0, 0.0)], 1.0, Domain::Continuous).unwrap();
        let d = discretize(&h, 1e-3, Discretization::Tustin).unwrap();
        assert!((d.gain - 5e-4).abs() < 1e-15);
        assert_eq!(d.zeros, vec![c(-1.0, 0.0)]);
        assert_eq!(d.poles, vec![c(1.0, 0.0)]);
    }

    #[test]
    fn prewarp_matches_at_its_frequency() {
        let h = Zpk::new(
            vec![c(-30.0, 0.0)],
            vec![c(-5.0, 200.0), c(-5.0, -200.0)],
            4e4,
            Domain::Continuous,
        )
        .unwrap();
        let w = 200.0;
        let d = discretize(&h, 1e-3, Discretization::TustinPrewarp { w }).unwrap();
        assert!(
            (d.freq_response(w) - h.freq_response(w)).norm() < 1e-9 * h.freq_response(w).norm()
        );
        let plain = discretize(&h, 1e-3, Discretization::Tustin).unwrap();
        assert!(
            (plain.freq_response(w) - h.freq_response(w)).norm() > 1e-3 * h.freq_response(w).norm()
        );
    }

    #[test]
    fn zoh_matches_step_invariance_of_second_order() {
        // ZOH is step invariant: the discrete step response equals the continuous one at t = kT.
        let (wn, zeta, ts) = (50.0f64, 0.3f64, 2e-3);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let h = Zpk::new(
            vec![],
            vec![c(-zeta * wn, wd), c(-zeta * wn, -wd)],
            wn * wn,
            Domain::Continuous,
        )
        .unwrap();
        let d = discretize(&h, ts, Discretization::Zoh).unwrap();
        let mut f = crate::lti::SosFilter::new(&d.to_sos()).unwrap();
        for k in 0..200 {
            let y = f.process(1.0);
            let t = k as f64 * ts; // the ZOH output at sample k is y(kT)
            let exact =
                1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
            assert!((y - exact).abs() < 1e-10, "k={k}: {y} vs {exact}");
        }
    }

    #[test]
    fn zoh_of_a_wide_band_oustaloup_matches_the_continuous_response() {
        // ORA of s^-0.5, N = 5 over 1e-3 … 1e3 rad/s: 11 poles from 6e-4 to 1.6e3 rad/s, so the
        // discrete poles crowd z = 1. Well below Nyquist ZOH is the continuous response times
        // the hold's e^{-jωT/2} sinc(ωT/2).
        let spec = crate::fractional::approx::ApproxSpec::new(
            crate::fractional::approx::Method::Oustaloup,
            -0.5,
            5,
        );
        let h = crate::fractional::approx::realize(&spec, None).unwrap().zpk;
        let d = discretize(&h, 1e-3, Discretization::Zoh).unwrap();
        assert!(d.is_stable());
        // Exact reference: the discrete state space itself (matrix exponential), evaluated
        // without any zeros; the zpk's zeros must reproduce it.
        let ssd = StateSpace::from_zpk(&h).unwrap().zoh(1e-3).unwrap();
        for w in [0.01f64, 0.1, 1.0, 10.0, 100.0, 1000.0, 3000.0] {
            let (a, b) = (d.freq_response(w), ssd.freq_response(w).unwrap());
            assert!((a / b - 1.0).norm() < 1e-8, "w={w}: {a} vs {b}");
        }
        // And well below Nyquist it is the continuous response behind the hold.
        for w in [0.01f64, 0.1, 1.0, 10.0] {
            let x = w * 1e-3 / 2.0;
            let hold = Complex64::from_polar(x.sin() / x, -x);
            let (a, b) = (d.freq_response(w), h.freq_response(w) * hold);
            assert!((a / b - 1.0).norm() < 2e-3, "w={w}: {a} vs {b}");
        }
    }

    #[test]
    fn matched_maps_roots_and_keeps_dc_gain() {
        let h = Zpk::new(
            vec![c(-10.0, 0.0)],
            vec![c(-1.0, 0.0), c(-100.0, 0.0)],
            30.0,
            Domain::Continuous,
        )
        .unwrap();
        let d = discretize(&h, 1e-3, Discretization::Matched).unwrap();
        assert!((d.freq_response(0.0).re - h.freq_response(0.0).re).abs() < 1e-12);
        assert!((d.poles[0] - c((-1e-3f64).exp(), 0.0)).norm() < 1e-15);
        assert!(discretize(&h, -1.0, Discretization::Tustin).is_err());
    }
}
