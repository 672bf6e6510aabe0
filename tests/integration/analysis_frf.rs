//! FRF estimation against discrete systems whose response is known exactly: a pure delay with
//! gain, and a gimbal-like chain (delay, lightly damped resonance, integrator 1/(Js)).

use gimbal_bench::analysis::frf::{FrfPoint, estimate_frf, sine_response};
use gimbal_bench::analysis::sweep::{SweepPlan, SweepSchedule};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

const TS: f64 = 1e-3;

/// A causal discrete system `y = z^-d · B(z^-1)/A(z^-1) · u`, `a[0] = 1`.
struct Discrete {
    delay: usize,
    b: Vec<f64>,
    a: Vec<f64>,
}

impl Discrete {
    fn simulate(&self, u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; u.len()];
        for k in 0..u.len() {
            let mut acc = 0.0;
            for (i, bi) in self.b.iter().enumerate() {
                if k >= self.delay + i {
                    acc += bi * u[k - self.delay - i];
                }
            }
            for (i, ai) in self.a.iter().enumerate().skip(1) {
                if k >= i {
                    acc -= ai * y[k - i];
                }
            }
            y[k] = acc;
        }
        y
    }

    /// Exact response at `f_hz`: the transfer function on the unit circle.
    fn response(&self, f_hz: f64) -> Complex64 {
        let zi = Complex64::from_polar(1.0, -TAU * f_hz * TS); // z^-1
        let poly = |c: &[f64]| {
            c.iter()
                .enumerate()
                .map(|(i, ci)| ci * zi.powu(i as u32))
                .sum::<Complex64>()
        };
        zi.powu(self.delay as u32) * poly(&self.b) / poly(&self.a)
    }
}

/// Polynomial product (series connection).
fn conv(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for (i, pi) in p.iter().enumerate() {
        for (j, qj) in q.iter().enumerate() {
            r[i + j] += pi * qj;
        }
    }
    r
}

/// Gimbal-like chain: 6-sample delay, a resonance pair (zeros at 26 Hz, poles at 32 Hz, like the
/// traverse axis's first bi-quad) with unit DC gain, and a forward-Euler integrator ts / (J (z-1)).
fn gimbal_like() -> Discrete {
    let pair = |f: f64, zeta: f64| {
        let w = TAU * f;
        let r = (-zeta * w * TS).exp();
        let th = w * TS * (1.0 - zeta * zeta).sqrt();
        vec![1.0, -2.0 * r * th.cos(), r * r]
    };
    let num = pair(26.0, 0.15);
    let den = pair(32.0, 0.25);
    let dc = num.iter().sum::<f64>() / den.iter().sum::<f64>();
    let num: Vec<f64> = num.iter().map(|c| c / dc).collect();
    let j = 0.0567;
    Discrete {
        delay: 6,
        b: conv(&num, &[0.0, TS / j]),
        a: conv(&den, &[1.0, -1.0]),
    }
}

fn sweep_input(s: &SweepSchedule) -> Vec<f64> {
    s.generator().map(|smp| smp.value).collect()
}

fn wrap180(x: f64) -> f64 {
    let r = x.rem_euclid(360.0);
    if r > 180.0 { r - 360.0 } else { r }
}

/// Largest gain (dB) and phase (deg, modulo 360) errors of the estimate against the system.
fn errors(points: &[FrfPoint], sys: &Discrete) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    for p in points {
        let h = sys.response(p.f_hz);
        let mag = 20.0 * h.norm().log10();
        let ph = h.arg().to_degrees();
        worst.0 = worst.0.max((p.mag_db - mag).abs());
        worst.1 = worst.1.max(wrap180(p.phase_deg - ph).abs());
    }
    worst
}

#[test]
fn delay_and_gain_recovered_over_the_traverse_sweep() {
    let plan = SweepPlan::traverse();
    let s = plan.schedule(TS).unwrap();
    let sys = Discrete {
        delay: 6,
        b: vec![0.37],
        a: vec![1.0],
    };
    let u = sweep_input(&s);
    let y = sys.simulate(&u);
    let frf = estimate_frf(&s, &u, &y).unwrap();
    assert_eq!(frf.len(), 781);
    let (dmag, dph) = errors(&frf, &sys);
    eprintln!("delay+gain: max |Δmag| = {dmag:.2e} dB, max |Δphase| = {dph:.2e}°");
    assert!(dmag < 1e-9 && dph < 1e-7, "{dmag} dB, {dph}°");
    // Unwrapped phase is the straight line -360 f d ts (no 360° jumps).
    for p in &frf {
        let expected = -360.0 * p.f_hz * 6.0 * TS;
        assert!(
            (p.phase_deg - expected).abs() < 1e-6,
            "{} Hz: {}",
            p.f_hz,
            p.phase_deg
        );
        assert!(p.coherence > 1.0 - 1e-9);
    }
}

#[test]
fn gimbal_like_chain_within_0_01_db_and_0_1_degree() {
    let sys = gimbal_like();
    let plan = SweepPlan::traverse();
    let s = plan.schedule(TS).unwrap();
    let u = sweep_input(&s);
    let y = sys.simulate(&u);
    let frf = estimate_frf(&s, &u, &y).unwrap();
    let (dmag, dph) = errors(&frf, &sys);
    eprintln!("gimbal-like: max |Δmag| = {dmag:.2e} dB, max |Δphase| = {dph:.2e}°");
    assert!(dmag < 0.01 && dph < 0.1, "{dmag} dB, {dph}°");
    // Continuous unwrapping: no jump between neighbours above 180°, and the integrator's -90°
    // plus the delay make the phase at 200 Hz well below -360°.
    for w in frf.windows(2) {
        assert!((w[1].phase_deg - w[0].phase_deg).abs() < 180.0);
    }
    let last = frf.last().unwrap();
    let exact = sys.response(last.f_hz).arg().to_degrees();
    assert!(last.phase_deg < -360.0, "{}", last.phase_deg);
    assert!(wrap180(last.phase_deg - exact).abs() < 0.1);
}

#[test]
fn coherence_falls_with_noise_as_predicted() {
    let plan = SweepPlan {
        start_hz: 10.0,
        end_hz: 200.0,
        step_hz: 10.0,
        cycles: 25,
        amplitude: 1.0,
        settle_cycles: 5,
    };
    let s = plan.schedule(TS).unwrap();
    let sys = Discrete {
        delay: 3,
        b: vec![2.0],
        a: vec![1.0],
    };
    let u = sweep_input(&s);
    let clean = sys.simulate(&u);
    // Noise power equal to the sine's power (A²/2 = 2): expected coherence 1/2.
    let sigma = 2.0f64.sqrt();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let normal = Normal::new(0.0, sigma).unwrap();
    let noisy: Vec<f64> = clean.iter().map(|v| v + normal.sample(&mut rng)).collect();
    let frf = estimate_frf(&s, &u, &noisy).unwrap();
    let mean_coh = frf.iter().map(|p| p.coherence).sum::<f64>() / frf.len() as f64;
    eprintln!("noisy sweep: mean coherence {mean_coh:.4} (expected 0.5)");
    assert!((mean_coh - 0.5).abs() < 0.03, "{mean_coh}");
    for p in &frf {
        assert!((0.0..=1.0).contains(&p.coherence));
        assert!(p.coherence < 0.7, "{} Hz: {}", p.f_hz, p.coherence);
    }
    // Gain still unbiased on average (noise averages out over 20 periods).
    // Gain unbiased, with the scatter of an efficient least-squares fit: the amplitude's standard
    // error is σ·√(2/N) for N samples in the window, so the normalised errors have RMS ≈ 1.
    let z2: f64 = frf
        .iter()
        .zip(s.steps())
        .map(|(p, st)| {
            let n = (st.n_samples - st.settle_samples) as f64;
            let amp = 10f64.powf(p.mag_db / 20.0); // |U| = 1 exactly
            ((amp - 2.0) / (sigma * (2.0 / n).sqrt())).powi(2)
        })
        .sum();
    let z_rms = (z2 / frf.len() as f64).sqrt();
    eprintln!("noisy sweep: RMS of normalised gain errors {z_rms:.3} (expected ≈ 1)");
    assert!((0.6..1.5).contains(&z_rms), "{z_rms}");
}

#[test]
fn truncated_record_gives_the_completed_steps() {
    let plan = SweepPlan::elevation();
    let s = plan.schedule(TS).unwrap();
    let u = sweep_input(&s);
    let y: Vec<f64> = u.iter().map(|v| -v).collect();
    let cut = s.steps()[10].end_sample() as usize + 17;
    let frf = estimate_frf(&s, &u[..cut], &y[..cut]).unwrap();
    assert_eq!(frf.len(), 11);
    assert!((frf[0].phase_deg.abs() - 180.0).abs() < 1e-9);
    assert!(frf[0].mag_db.abs() < 1e-9);
    assert!(estimate_frf(&s, &u[..100], &y[..100]).is_err());
    assert!(estimate_frf(&s, &u, &y[..cut]).is_err());
}

#[test]
fn sine_response_of_a_first_order_lag() {
    // y[k] = a y[k-1] + (1-a) u[k]: H = (1-a) / (1 - a z^-1).
    let a = 0.9;
    let sys = Discrete {
        delay: 0,
        b: vec![1.0 - a],
        a: vec![1.0, -a],
    };
    let f = 13.0;
    let u: Vec<f64> = (0..3000)
        .map(|k| (TAU * f * k as f64 * TS + 0.3).sin())
        .collect();
    let y = sys.simulate(&u);
    // Skip the transient: 0.9^1000 is negligible.
    let p = sine_response(f, TS, &u[1000..], &y[1000..]).unwrap();
    let h = sys.response(f);
    assert!((p.mag_db - 20.0 * h.norm().log10()).abs() < 1e-9, "{p:?}");
    assert!((p.phase_deg - h.arg().to_degrees()).abs() < 1e-7, "{p:?}");
    // Phase lag of a lag is in (-90°, 0).
    assert!(p.phase_deg < 0.0 && p.phase_deg > -90.0);
    // Recovered through FrfPoint::response too.
    assert!((p.response() - h).norm() < 1e-9);
}
