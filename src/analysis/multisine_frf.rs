//! FRF estimation from a periodic multisine record ([`crate::analysis::multisine`]): the lines
//! from the DFT of each whole period of the input and the output, averaged over the periods, and
//! the noise from the scatter between the periods.
//!
//! # Method
//! The transient periods are skipped. For each analysed period `p = 1 … P` and each line `k`
//! (harmonic `m_k` of the period's `N` samples), `U_p(k)` and `Y_p(k)` are the DFT of the
//! period's input and output at bin `m_k` — exact, without leakage, for anything periodic in
//! the period; a constant (a gyro bias, an integrator's rate offset) falls in bin 0. Then
//! - the response is the ratio of the averaged spectra, `Ĥ = Ȳ / Ū` (`Ū`, `Ȳ` the means over
//!   the periods): consistent also in closed loop, where noise reaches the input through the
//!   controller, because the averages keep only what is periodic, the excitation's response;
//! - its **standard error** comes from what each period leaves unexplained,
//!   `E_p = Y_p − Ĥ U_p`: `σ̂² = Σ_p |E_p|² / (P (P − 1) |Ū|²)`, the variance of the mean of
//!   `E_p / Ū` over P periods (in open loop `U_p` is the same every period and this is the sample
//!   variance of the per-period FRFs `Y_p / U_p`, divided by P);
//! - its **coherence** is `γ = |Ĥ|² / (|Ĥ|² + σ̂²)`: the share of the estimate's mean square
//!   that is not noise, in [0, 1], 1 for noise-free periodic data, falling as the scatter grows
//!   (and with a transient that has not died out, which makes the periods differ). The relative
//!   standard error follows from it, `σ̂ / |Ĥ| = √((1 − γ) / γ)`.
//!
//! A stepped sine's coherence ([`crate::analysis::frf`]) is another measure — the share of the
//! output's energy in its window that the fitted sine explains, a per-sample signal-to-noise
//! ratio — so the two are not comparable in value: this one is about the estimate, which is why
//! it is close to 1 even where a single period is noisy. The identification weights by it the
//! same way (a point of γ = 0.5 has a standard error as large as the response).
//!
//! Phases follow [`crate::analysis::frf`]'s conventions: the first line in (−180°, 180°], the
//! rest unwrapped along frequency.

use num_complex::Complex64;

use crate::analysis::frf::{FrfPoint, unwrap_phase_deg};
use crate::analysis::multisine::{MultisineSchedule, twiddles};
use crate::analysis::signal::{check_finite, check_same_len};
use crate::error::{Error, Result};

/// The FRF of a multisine record.
#[derive(Debug, Clone, PartialEq)]
pub struct MultisineFrf {
    /// One point per line, the same shape as a stepped sine's: coherence γ as defined above.
    pub points: Vec<FrfPoint>,
    /// The complex response `Ĥ` of each line.
    pub responses: Vec<Complex64>,
    /// Standard error of each `Ĥ` relative to its magnitude, `σ̂ / |Ĥ|`.
    pub relative_std_error: Vec<f64>,
    /// Analysed periods that the record covered (≤ the plan's).
    pub periods: u32,
}

/// Per-line spectra of one period.
struct PeriodSpectra {
    u: Vec<Complex64>,
    y: Vec<Complex64>,
}

/// Estimates the FRF from a recorded multisine. `input` (e.g. the torque command) and `output`
/// (e.g. the gyro rate) are sampled at the schedule's period, sample 0 being the excitation's
/// first sample. Analysed periods the record does not fully cover are left out; at least two
/// are needed.
pub fn estimate_multisine_frf(
    schedule: &MultisineSchedule,
    input: &[f64],
    output: &[f64],
) -> Result<MultisineFrf> {
    check_same_len("input", input, "output", output)?;
    check_finite("input", input)?;
    check_finite("output", output)?;
    let n = schedule.period_samples() as usize;
    let len = input.len() as u64;
    let covered: Vec<std::ops::Range<u64>> = (0..schedule.plan().periods)
        .map_while(|p| schedule.analysed_period(p))
        .take_while(|r| r.end <= len)
        .collect();
    if covered.len() < 2 {
        let need = schedule.transient_samples() + 2 * schedule.period_samples();
        return Err(Error::param(
            "length of input",
            input.len(),
            format!(
                "at least {need} samples (the {} transient periods and two analysed ones)",
                schedule.plan().transient_periods
            ),
        ));
    }
    let (cos_t, sin_t) = twiddles(n);
    let harmonics: Vec<usize> = schedule
        .lines()
        .iter()
        .map(|l| (l.harmonic % n as u64) as usize)
        .collect();
    let spectra: Vec<PeriodSpectra> = covered
        .iter()
        .map(|r| {
            let a = r.start as usize;
            let (u, y) = (&input[a..a + n], &output[a..a + n]);
            let mut su = Vec::with_capacity(harmonics.len());
            let mut sy = Vec::with_capacity(harmonics.len());
            for &m in &harmonics {
                let (mut ur, mut ui, mut yr, mut yi) = (0.0, 0.0, 0.0, 0.0);
                let mut idx = 0usize;
                for (&uv, &yv) in u.iter().zip(y) {
                    // e^{−i 2π m j / N} = cos − i sin.
                    let (c, s) = (cos_t[idx], sin_t[idx]);
                    ur += uv * c;
                    ui -= uv * s;
                    yr += yv * c;
                    yi -= yv * s;
                    idx += m;
                    if idx >= n {
                        idx -= n;
                    }
                }
                su.push(Complex64::new(ur, ui));
                sy.push(Complex64::new(yr, yi));
            }
            PeriodSpectra { u: su, y: sy }
        })
        .collect();
    let p = spectra.len() as f64;
    let mut points = Vec::with_capacity(harmonics.len());
    let mut responses = Vec::with_capacity(harmonics.len());
    let mut rel = Vec::with_capacity(harmonics.len());
    for (k, line) in schedule.lines().iter().enumerate() {
        let u_mean = spectra.iter().map(|s| s.u[k]).sum::<Complex64>() / p;
        let y_mean = spectra.iter().map(|s| s.y[k]).sum::<Complex64>() / p;
        if u_mean.norm().is_nan() || u_mean.norm() <= 0.0 {
            return Err(Error::numerical(
                "multisine frequency response",
                format!("the input has no component at {} Hz", line.f_hz),
            ));
        }
        let h = y_mean / u_mean;
        let scatter: f64 = spectra
            .iter()
            .map(|s| (s.y[k] - h * s.u[k]).norm_sqr())
            .sum();
        let var = scatter / (p * (p - 1.0) * u_mean.norm_sqr());
        let mag_db = 20.0 * h.norm().log10();
        if !(mag_db.is_finite() && var.is_finite()) {
            return Err(Error::numerical(
                "multisine frequency response",
                format!("the output has no measurable component at {} Hz", line.f_hz),
            ));
        }
        let mut phase_deg = h.arg().to_degrees();
        if phase_deg <= -180.0 {
            phase_deg += 360.0;
        }
        let h2 = h.norm_sqr();
        points.push(FrfPoint {
            f_hz: line.f_hz,
            mag_db,
            phase_deg,
            coherence: (h2 / (h2 + var)).clamp(0.0, 1.0),
        });
        responses.push(h);
        rel.push(var.sqrt() / h.norm());
    }
    let mut phases: Vec<f64> = points.iter().map(|q| q.phase_deg).collect();
    unwrap_phase_deg(&mut phases);
    for (q, ph) in points.iter_mut().zip(phases) {
        q.phase_deg = ph;
    }
    Ok(MultisineFrf {
        points,
        responses,
        relative_std_error: rel,
        periods: covered.len() as u32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::multisine::MultisinePlan;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// A second-order section with poles at radius 0.9 (transient gone within the transient
    /// period) and a pure delay of 3 samples:
    /// `y = z⁻³ (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²) u`.
    const B: [f64; 3] = [0.2, 0.3, -0.1];
    const A: [f64; 2] = [-1.2, 0.81];
    const DELAY: usize = 3;

    fn filter(u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; u.len()];
        let at = |k: isize| if k >= 0 { u[k as usize] } else { 0.0 };
        for k in 0..u.len() {
            let kk = k as isize - DELAY as isize;
            let mut v = B[0] * at(kk) + B[1] * at(kk - 1) + B[2] * at(kk - 2);
            if k >= 1 {
                v -= A[0] * y[k - 1];
            }
            if k >= 2 {
                v -= A[1] * y[k - 2];
            }
            y[k] = v;
        }
        y
    }

    fn exact(f_hz: f64, ts: f64) -> Complex64 {
        let z1 = Complex64::from_polar(1.0, -std::f64::consts::TAU * f_hz * ts);
        let num = B[0] + B[1] * z1 + B[2] * z1 * z1;
        let den = 1.0 + A[0] * z1 + A[1] * z1 * z1;
        z1.powi(DELAY as i32) * num / den
    }

    fn plan() -> MultisinePlan {
        MultisinePlan {
            start_hz: 4.0,
            end_hz: 400.0,
            step_hz: 2.0,
            amplitude: 1.0,
            periods: 6,
            transient_periods: 1,
        }
    }

    fn record(s: &MultisineSchedule) -> Vec<f64> {
        (0..s.total_samples())
            .map(|k| s.value_at_sample(k).unwrap())
            .collect()
    }

    #[test]
    fn exact_on_a_noise_free_discrete_filter() {
        let s = plan().schedule(1e-3).unwrap();
        let u = record(&s);
        // A constant offset on the output (an integrator's rate offset, a gyro bias) is in
        // bin 0 and changes nothing.
        let y: Vec<f64> = filter(&u).iter().map(|v| v + 0.37).collect();
        let frf = estimate_multisine_frf(&s, &u, &y).unwrap();
        assert_eq!((frf.points.len(), frf.periods), (199, 6));
        let mut worst: f64 = 0.0;
        for (p, h) in frf.points.iter().zip(&frf.responses) {
            let want = exact(p.f_hz, 1e-3);
            worst = worst.max((h / want - 1.0).norm());
            assert!(
                (p.response() / want - 1.0).norm() < 1e-9,
                "{} Hz: {} vs {want} (Ĥ {h})",
                p.f_hz,
                p.response()
            );
            assert!(
                p.coherence > 1.0 - 1e-12,
                "{} Hz: γ = {}",
                p.f_hz,
                p.coherence
            );
        }
        println!("noise-free filter: worst relative error {worst:.2e}");
        assert!(worst < 1e-9);
        // The phase is unwrapped along the lines: the 3-sample delay alone is −0.43 turns at
        // 400 Hz, so the phase runs well past −180°.
        let last = frf.points.last().unwrap();
        let want = exact(last.f_hz, 1e-3).arg().to_degrees();
        assert!(
            ((last.phase_deg - want) / 360.0 - ((last.phase_deg - want) / 360.0).round()).abs()
                < 1e-9
        );
        assert!(
            frf.points
                .windows(2)
                .all(|w| (w[1].phase_deg - w[0].phase_deg).abs() < 180.0)
        );
    }

    #[test]
    fn coherence_falls_with_noise_and_the_standard_error_is_the_noise_s() {
        let s = plan().schedule(1e-3).unwrap();
        let u = record(&s);
        let clean = filter(&u);
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let mut last_mean_gap = 0.0;
        for sigma in [1e-3, 1e-2, 1e-1] {
            let y: Vec<f64> = clean
                .iter()
                .map(|v| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    v + sigma * z
                })
                .collect();
            let frf = estimate_multisine_frf(&s, &u, &y).unwrap();
            let gap =
                frf.points.iter().map(|p| 1.0 - p.coherence).sum::<f64>() / frf.points.len() as f64;
            // White noise of σ per sample has E|DFT|² = N σ² per period; a line of amplitude a
            // is a N / 2: the mean over P periods has σ_H = 2 σ / (a |H| √(N P)).
            let n = s.period_samples() as f64;
            let a = s.line_amplitude();
            let mut ratio_sum = 0.0;
            let mut within = 0usize;
            for ((p, h), rel) in frf
                .points
                .iter()
                .zip(&frf.responses)
                .zip(&frf.relative_std_error)
            {
                let want = exact(p.f_hz, 1e-3);
                let predicted = 2.0 * sigma / (a * want.norm() * (n * 6.0).sqrt());
                ratio_sum += rel / predicted;
                // |Ĥ − H|² / σ̂² follows F(2, 2(P−1)) = F(2, 10): P(F > 14.5) ≈ 1e-3.
                if (h - want).norm() <= 3.8 * rel * h.norm() {
                    within += 1;
                }
                assert!(((1.0 / p.coherence - 1.0).sqrt() - rel).abs() < 1e-9 * rel.max(1.0));
            }
            let mean_ratio = ratio_sum / frf.points.len() as f64;
            println!(
                "σ = {sigma}: mean 1 − γ = {gap:.3e}, estimated / predicted standard error {mean_ratio:.3}, \
                 {within} of {} lines within 3.8 σ̂",
                frf.points.len()
            );
            // E[σ̂] over σ is √(χ²₁₀/10)'s mean, 0.975; the mean of 199 such ratios is within
            // ±0.05 with a wide margin (each has a relative sd of 0.22).
            assert!((mean_ratio - 0.975).abs() < 0.1, "{mean_ratio}");
            assert!(within >= 190, "{within} of 199");
            assert!(gap > 4.0 * last_mean_gap, "{gap} after {last_mean_gap}");
            last_mean_gap = gap;
        }
    }

    #[test]
    fn too_short_a_record_is_refused() {
        let s = plan().schedule(1e-3).unwrap();
        let u = record(&s);
        let y = filter(&u);
        let short = (s.transient_samples() + 2 * s.period_samples() - 1) as usize;
        let msg = estimate_multisine_frf(&s, &u[..short], &y[..short])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("at least 1500 samples"), "{msg}");
        let two = short + 1;
        assert_eq!(
            estimate_multisine_frf(&s, &u[..two], &y[..two])
                .unwrap()
                .periods,
            2
        );
        assert!(estimate_multisine_frf(&s, &u, &y[1..]).is_err());
    }
}
