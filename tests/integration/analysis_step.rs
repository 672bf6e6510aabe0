//! Step metrics against analytic first- and second-order step responses; the expected times
//! are found by bisection on the analytic formulas, independently of the sampled estimator.

use gimbal_bench::analysis::step::{StepOptions, step_metrics, step_metrics_with};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

/// Unit step response of ωn² / (s² + 2ζωn s + ωn²), 0 < ζ < 1.
fn second_order(zeta: f64, wn: f64, t: f64) -> f64 {
    if t <= 0.0 {
        return 0.0;
    }
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let phi = zeta.acos();
    1.0 - (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + phi).sin()
}

/// Root of `f` in [a, b] by bisection (f(a) and f(b) of opposite signs).
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// First time the analytic response reaches `level` (scan on a fine grid, then bisect).
fn first_time_at(f: &impl Fn(f64) -> f64, level: f64) -> f64 {
    let h = 1e-5;
    let mut t = 0.0;
    while f(t + h) < level {
        t += h;
    }
    bisect(|x| f(x) - level, t, t + h)
}

/// Last time the analytic response is outside `1 ± band` before `t_end`.
fn settling_time_of(f: &impl Fn(f64) -> f64, band: f64, t_end: f64) -> f64 {
    let h = 1e-5;
    let mut t = t_end;
    while (f(t) - 1.0).abs() <= band {
        t -= h;
    }
    let edge = if f(t) > 1.0 { 1.0 + band } else { 1.0 - band };
    bisect(|x| f(x) - edge, t, t + h)
}

fn sampled(f: impl Fn(f64) -> f64, ts: f64, t_end: f64) -> (Vec<f64>, Vec<f64>) {
    let n = (t_end / ts).round() as usize + 1;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
    let y = t.iter().map(|&x| f(x)).collect();
    (t, y)
}

#[test]
fn second_order_zeta_0_5_wn_10() {
    let (zeta, wn) = (0.5, 10.0);
    let f = |t: f64| second_order(zeta, wn, t);
    let (t, y) = sampled(f, 1e-4, 3.0);
    let m = step_metrics(&t, &y, 1.0, 0.0).unwrap();

    let overshoot = 100.0 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    assert!((overshoot - 16.3033).abs() < 1e-4);
    let peak_time = PI / (wn * (1.0 - zeta * zeta).sqrt());
    let rise = first_time_at(&f, 0.9) - first_time_at(&f, 0.1);
    let settle = settling_time_of(&f, 0.02, 3.0);
    eprintln!(
        "ζ=0.5: overshoot {:.5} % (exact {overshoot:.5}), peak {:.6} s ({peak_time:.6}), \
         rise {:.6} s ({rise:.6}), settling {:.6} s ({settle:.6})",
        m.overshoot_pct,
        m.peak_time_s,
        m.rise_time_s.unwrap(),
        m.settling_time_s.unwrap()
    );
    assert!((m.overshoot_pct - overshoot).abs() < 1e-4, "{m:?}");
    assert!((m.peak_time_s - peak_time).abs() < 1e-4, "{m:?}");
    assert!((m.rise_time_s.unwrap() - rise).abs() < 1e-6, "{m:?}");
    assert!((m.delay_time_s.unwrap() - first_time_at(&f, 0.5)).abs() < 1e-6);
    // Linear interpolation of the band entry, where the response is nearly flat, costs ~1e-6 s.
    assert!((m.settling_time_s.unwrap() - settle).abs() < 1e-5, "{m:?}");
    assert!(m.steady_state_error.unwrap().abs() < 1e-6);
    assert!((m.overshoot_final_pct.unwrap() - overshoot).abs() < 1e-3);
}

#[test]
fn first_order_with_dead_time_and_offset_start() {
    // y = 3 + 2 (1 - e^{-(t - 0.5 - Td)/τ}) after a step from 3 to 5 at t = 0.5.
    let (tau, td, t_step) = (0.05, 0.0064, 0.5);
    let g = |t: f64| {
        let s = t - t_step - td;
        if s <= 0.0 {
            3.0
        } else {
            3.0 + 2.0 * (1.0 - (-s / tau).exp())
        }
    };
    let (t, y) = sampled(g, 1e-4, 2.0);
    let m = step_metrics(&t, &y, 5.0, t_step).unwrap();
    assert!((m.initial_value - 3.0).abs() < 1e-12);
    let close = |a: f64, b: f64| (a - b).abs() < 2e-6;
    assert!(close(m.rise_time_s.unwrap(), tau * 9f64.ln()), "{m:?}");
    assert!(
        close(m.delay_time_s.unwrap(), td + tau * 2f64.ln()),
        "{m:?}"
    );
    assert!(
        close(m.dead_time_s.unwrap(), td + tau * (1.0f64 / 0.98).ln()),
        "{m:?}"
    );
    assert!(
        close(m.settling_time_s.unwrap(), td + tau * 50f64.ln()),
        "{m:?}"
    );
    assert_eq!(m.overshoot_pct, 0.0);
    // Negative step: same times.
    let yn: Vec<f64> = y.iter().map(|v| -v).collect();
    let mn = step_metrics(&t, &yn, -5.0, t_step).unwrap();
    assert!(close(mn.rise_time_s.unwrap(), tau * 9f64.ln()));
    assert!(close(
        mn.settling_time_s.unwrap(),
        m.settling_time_s.unwrap()
    ));
}

#[test]
fn steady_state_error_of_a_response_short_of_the_command() {
    let f = |t: f64| 0.8 * (1.0 - (-t / 0.1).exp());
    let (t, y) = sampled(f, 1e-3, 3.0);
    let m = step_metrics(&t, &y, 1.0, 0.0).unwrap();
    assert!((m.steady_state_error.unwrap() - 0.2).abs() < 1e-9, "{m:?}");
    assert!(m.rise_time_s.is_none()); // never reaches 90 % of the command
    assert_eq!(m.overshoot_pct, 0.0);
    // The tail's mean sits a hair below its last samples: no overshoot to speak of.
    assert!(m.overshoot_final_pct.unwrap() < 1e-9, "{m:?}");
    // Settling band is ±2 % of the step around the final value 0.8: 0.1 ln(0.8 / 0.02).
    assert!(
        (m.settling_time_s.unwrap() - 0.1 * 40f64.ln()).abs() < 1e-5,
        "{m:?}"
    );
}

#[test]
fn mild_noise_barely_moves_the_metrics() {
    let f = |t: f64| second_order(0.5, 10.0, t);
    let (t, clean) = sampled(f, 1e-3, 3.0);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.002).unwrap();
    let y: Vec<f64> = clean.iter().map(|v| v + noise.sample(&mut rng)).collect();
    let m0 = step_metrics(&t, &clean, 1.0, 0.0).unwrap();
    let m = step_metrics(&t, &y, 1.0, 0.0).unwrap();
    assert!((m.overshoot_pct - m0.overshoot_pct).abs() < 1.0, "{m:?}");
    assert!(
        (m.rise_time_s.unwrap() - m0.rise_time_s.unwrap()).abs() < 2e-3,
        "{m:?}"
    );
    assert!(
        (m.settling_time_s.unwrap() - m0.settling_time_s.unwrap()).abs() < 0.06,
        "{m:?}"
    );
    assert!(m.steady_state_error.unwrap().abs() < 2e-3);
}

#[test]
fn noise_above_the_band_means_not_settled() {
    let f = |t: f64| second_order(0.5, 10.0, t);
    let (t, clean) = sampled(f, 1e-3, 3.0);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.05).unwrap();
    let y: Vec<f64> = clean.iter().map(|v| v + noise.sample(&mut rng)).collect();
    let m = step_metrics(&t, &y, 1.0, 0.0).unwrap();
    assert!(
        m.settling_time_s.is_none() && m.steady_state_value.is_none(),
        "{m:?}"
    );
    assert!(m.overshoot_pct.is_finite() && m.peak_time_s.is_finite());
    // A wider band accepts it.
    let wide = StepOptions {
        settling_band: 0.25,
        ..Default::default()
    };
    let mw = step_metrics_with(&t, &y, 1.0, 0.0, &wide).unwrap();
    assert!(mw.settling_time_s.is_some(), "{mw:?}");
}
