//! Stabilization accuracy (thesis 7.2) and tracking accuracy (7.3) against analytic sines.

use gimbal_bench::analysis::accuracy::{stabilization_accuracy, tracking_accuracy};
use std::f64::consts::{SQRT_2, TAU};

/// σ of the angle from a rate `A cos ωt` over whole periods: `A / (ω √2)`, times the N−1
/// correction `√(N / (N − 1))` of the sample standard deviation.
fn expected_sigma_mrad(a: f64, w: f64, n: usize) -> f64 {
    1000.0 * a / (w * SQRT_2) * (n as f64 / (n as f64 - 1.0)).sqrt()
}

#[test]
fn yaw_disturbance_sine_rate() {
    // Table 7.6 yaw: 0.4 Hz, 9 °/s; 10 whole periods at 1 kHz.
    let ts = 1e-3;
    let f = 0.4;
    let w = TAU * f;
    let a = 9f64.to_radians();
    let n = (10.0 / f / ts).round() as usize;
    let rate: Vec<f64> = (0..n).map(|k| a * (w * k as f64 * ts).cos()).collect();
    let acc = stabilization_accuracy(ts, &rate).unwrap();
    let want = expected_sigma_mrad(a, w, n);
    eprintln!("yaw sine: σ = {:.6} mrad (exact {want:.6})", acc.sigma_mrad);
    assert!((acc.sigma_mrad / want - 1.0).abs() < 1e-4, "{acc:?}");
    // Peak of the angle is A/ω, to ~0.1 %: on N discrete samples Σ k cos(ωk ts) = −N/2 ≠ 0, so the
    // detrend removes a small line (slope −6A/N² per sample) whose integral bends the angle.
    assert!(
        (acc.peak_mrad / (1000.0 * a / w) - 1.0).abs() < 2e-3,
        "{acc:?}"
    );
    assert!((acc.removed_trend.slope * ts + 6.0 * a / (n * n) as f64).abs() < 1e-12);

    // Gyro bias and linear drift are removed by the detrend: same figure, trend reported.
    let drifting: Vec<f64> = rate
        .iter()
        .enumerate()
        .map(|(k, r)| r + 0.01 + 2e-4 * k as f64 * ts)
        .collect();
    let acc2 = stabilization_accuracy(ts, &drifting).unwrap();
    assert!((acc2.sigma_mrad / want - 1.0).abs() < 1e-4, "{acc2:?}");
    // Least squares is linear: the removed line is the added one plus the sine's own leak.
    let d_offset = acc2.removed_trend.offset - acc.removed_trend.offset;
    let d_slope = acc2.removed_trend.slope - acc.removed_trend.slope;
    assert!((d_offset - 0.01).abs() < 1e-12, "{acc2:?}");
    assert!((d_slope - 2e-4).abs() < 1e-12, "{acc2:?}");
}

#[test]
fn tracking_statistics() {
    // error = 1 mrad bias + 3 mrad sine over whole periods.
    let n = 10_000;
    let e: Vec<f64> = (0..n)
        .map(|k| 1e-3 + 3e-3 * (TAU * 5.0 * k as f64 / n as f64).sin())
        .collect();
    let acc = tracking_accuracy(&e).unwrap();
    let sigma = 3.0 / SQRT_2 * (n as f64 / (n as f64 - 1.0)).sqrt();
    assert!((acc.sigma_mrad - sigma).abs() < 1e-9, "{acc:?}");
    assert!((acc.mean_mrad - 1.0).abs() < 1e-9, "{acc:?}");
    assert!(
        (acc.rms_mrad - (1.0f64 + 4.5).sqrt()).abs() < 1e-9,
        "{acc:?}"
    );
    assert!(tracking_accuracy(&[1.0]).is_err());
    assert!(stabilization_accuracy(0.0, &[1.0, 2.0, 3.0]).is_err());
}
