//! Time responses against analytic solutions: first- and second-order lags, integrators,
//! impulse responses, a delayed step through forced_response, and discrete filters.

use gimbal_bench::lti::{Complex64, Domain, Zpk, forced_response, impulse_response, step_response};

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

fn max_err(y: &[f64], t: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    y.iter()
        .zip(t)
        .map(|(y, &t)| (y - f(t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn first_order_step_and_impulse() {
    // K/(τ s + 1) = (K/τ)/(s + 1/τ).
    let (k, tau) = (2.5, 0.04);
    let h = Zpk::new(
        vec![],
        vec![c(-1.0 / tau, 0.0)],
        k / tau,
        Domain::Continuous,
    )
    .unwrap();
    let r = step_response(&h, 0.3, 1e-3).unwrap();
    assert_eq!(r.t.len(), 301);
    assert!((r.t[300] - 0.3).abs() < 1e-15);
    let e = max_err(&r.y, &r.t, |t| k * (1.0 - (-t / tau).exp()));
    assert!(e < 1e-12, "step error {e:e}");
    let r = impulse_response(&h, 0.3, 1e-3).unwrap();
    let e = max_err(&r.y, &r.t, |t| k / tau * (-t / tau).exp());
    assert!(e < 1e-10, "impulse error {e:e}");
}

#[test]
fn second_order_underdamped_step_and_impulse() {
    let (wn, z) = (30.0f64, 0.2f64);
    let wd = wn * (1.0 - z * z).sqrt();
    let h = Zpk::new(
        vec![],
        vec![c(-z * wn, wd), c(-z * wn, -wd)],
        wn * wn,
        Domain::Continuous,
    )
    .unwrap();
    let r = step_response(&h, 1.0, 5e-4).unwrap();
    let e = max_err(&r.y, &r.t, |t| {
        1.0 - (-z * wn * t).exp() * ((wd * t).cos() + z * wn / wd * (wd * t).sin())
    });
    assert!(e < 1e-11, "step error {e:e}");
    // Peak overshoot exp(−πζ/√(1−ζ²)) appears in the samples (to within the grid).
    let peak = r.y.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let want = 1.0 + (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
    assert!((peak - want).abs() < 1e-4, "{peak} vs {want}");
    let r = impulse_response(&h, 1.0, 5e-4).unwrap();
    let e = max_err(&r.y, &r.t, |t| {
        wn * wn / wd * (-z * wn * t).exp() * (wd * t).sin()
    });
    assert!(e < 1e-9, "impulse error {e:e}");
}

#[test]
fn integrators() {
    let one = Zpk::new(vec![], vec![c(0.0, 0.0)], 3.0, Domain::Continuous).unwrap();
    let r = step_response(&one, 2.0, 1e-2).unwrap();
    assert!(max_err(&r.y, &r.t, |t| 3.0 * t) < 1e-13);
    let two = Zpk::new(
        vec![],
        vec![c(0.0, 0.0), c(0.0, 0.0)],
        1.0,
        Domain::Continuous,
    )
    .unwrap();
    let r = step_response(&two, 2.0, 1e-2).unwrap();
    assert!(max_err(&r.y, &r.t, |t| t * t / 2.0) < 1e-13);
    // Biproper system: the step starts at the feedthrough. (s+2)/(s+1): 2 − e^{−t}.
    let lead = Zpk::new(
        vec![c(-2.0, 0.0)],
        vec![c(-1.0, 0.0)],
        1.0,
        Domain::Continuous,
    )
    .unwrap();
    let r = step_response(&lead, 3.0, 1e-2).unwrap();
    assert!(max_err(&r.y, &r.t, |t| 2.0 - (-t).exp()) < 1e-13);
}

#[test]
fn forced_delayed_step_is_exact_under_zoh() {
    // u = 0 before t0, 1 from t0 on (piecewise constant, so ZOH is exact).
    let h = Zpk::new(vec![], vec![c(-5.0, 0.0)], 5.0, Domain::Continuous).unwrap();
    let dt = 1e-3;
    let t: Vec<f64> = (0..1000).map(|k| k as f64 * dt).collect();
    let k0 = 200;
    let u: Vec<f64> = (0..1000).map(|k| if k >= k0 { 1.0 } else { 0.0 }).collect();
    let r = forced_response(&h, &t, &u).unwrap();
    let t0 = k0 as f64 * dt;
    let e = max_err(&r.y, &r.t, |t| {
        if t < t0 - 1e-12 {
            0.0
        } else {
            1.0 - (-5.0 * (t - t0)).exp()
        }
    });
    assert!(e < 1e-12, "{e:e}");
    // Errors name the parameter.
    let e = forced_response(&h, &t, &u[..10]).unwrap_err();
    assert!(e.to_string().contains("invalid u"), "{e}");
    let mut bad_t = t.clone();
    bad_t[500] += 3e-4;
    let e = forced_response(&h, &bad_t, &u).unwrap_err();
    assert!(e.to_string().contains("uniform spacing"), "{e}");
}

#[test]
fn discrete_step_and_errors() {
    // H(z) = (1 − a)/(z − a): step response 1 − a^k.
    let (a, ts) = (0.9, 1e-3);
    let h = Zpk::new(vec![], vec![c(a, 0.0)], 1.0 - a, Domain::Discrete { ts }).unwrap();
    let r = step_response(&h, 0.05, ts).unwrap();
    for (k, y) in r.y.iter().enumerate() {
        assert!((y - (1.0 - a.powi(k as i32))).abs() < 1e-14, "k={k}");
    }
    // Unit-sample response (1 − a) a^{k−1} for k ≥ 1.
    let r = impulse_response(&h, 0.01, ts).unwrap();
    assert_eq!(r.y[0], 0.0);
    for k in 1..r.y.len() {
        assert!((r.y[k] - (1.0 - a) * a.powi(k as i32 - 1)).abs() < 1e-15);
    }
    let e = step_response(&h, 0.05, 2e-3).unwrap_err();
    assert!(e.to_string().contains("invalid dt"), "{e}");
    assert!(step_response(&h, 0.05, 0.0).is_err());
    assert!(step_response(&h, f64::NAN, ts).is_err());
    let improper = Zpk::new(vec![c(-1.0, 0.0)], vec![], 1.0, Domain::Continuous).unwrap();
    assert!(step_response(&improper, 1.0, 1e-3).is_err());
}
