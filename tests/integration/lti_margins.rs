//! Margins, peak sensitivity and bandwidth against analytic figures, for rational loops, exact
//! fractional operators and delays; and a property test against a brute-force dense grid.

use std::f64::consts::PI;

use gimbal_bench::lti::{
    Complex64, Discretization, Domain, FeedbackSign, FnResponse, FrequencyModel, FrequencyResponse,
    GridOptions, Zpk, closed_loop_bandwidth, discretize, feedback, peak_complementary_sensitivity,
    peak_sensitivity, stability_margins, unity,
};
use proptest::prelude::*;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

fn real_poles(k: f64, poles: &[f64]) -> Zpk {
    Zpk::new(
        vec![],
        poles.iter().map(|&p| c(p, 0.0)).collect(),
        k,
        Domain::Continuous,
    )
    .unwrap()
}

#[test]
fn gain_margin_of_third_order_integrating_loop() {
    // L = K/(s(s+1)(s+2)): phase −180° at ω = √2 where |L| = K/6, so gm = 6/K.
    for k in [0.5, 1.0, 2.0, 4.0] {
        let l = real_poles(k, &[0.0, -1.0, -2.0]);
        let m = stability_margins(&l, &GridOptions::default()).unwrap();
        assert!(
            (m.gm - 6.0 / k).abs() < 1e-12 * 6.0 / k,
            "K={k}: gm {}",
            m.gm
        );
        assert!((m.wcg - 2f64.sqrt()).abs() < 1e-12, "K={k}: wcg {}", m.wcg);
        assert!((m.gm_db - 20.0 * (6.0 / k).log10()).abs() < 1e-10);
        // Gain crossover: K = ω √(ω²+1) √(ω²+4), pm = 180 − 90 − atan ω − atan(ω/2).
        let wc = m.wcp;
        assert!((wc * (wc * wc + 1.0).sqrt() * (wc * wc + 4.0).sqrt() - k).abs() < 1e-12 * k);
        let pm = 90.0 - wc.atan().to_degrees() - (wc / 2.0).atan().to_degrees();
        assert!((m.pm - pm).abs() < 1e-9, "K={k}: pm {} vs {pm}", m.pm);
    }
}

#[test]
fn second_order_loop_pm_ms_and_bandwidth() {
    // L = K/(s(s+1)): ωc² = (√(1+4K²) − 1)/2, pm = 90° − atan ωc; no phase crossover.
    for k in [0.5, 2.0, 10.0] {
        let l = real_poles(k, &[0.0, -1.0]);
        let opts = GridOptions::default();
        let m = stability_margins(&l, &opts).unwrap();
        let wc = (((1.0 + 4.0 * k * k).sqrt() - 1.0) / 2.0).sqrt();
        assert!((m.wcp - wc).abs() < 1e-12 * wc);
        assert!((m.pm - (90.0 - wc.atan().to_degrees())).abs() < 1e-10);
        assert!(m.gm.is_infinite() && m.wcg.is_nan());
        // |S|² = x(1+x)/((K−x)² + x), x = ω²: maximal at x = (K + √(K² + 2K))/2.
        let x = (k + (k * k + 2.0 * k).sqrt()) / 2.0;
        let ms = (x * (1.0 + x) / ((k - x).powi(2) + x)).sqrt();
        let p = peak_sensitivity(&l, &opts).unwrap();
        assert!(
            (p.value - ms).abs() < 1e-12 * ms,
            "K={k}: Ms {} vs {ms}",
            p.value
        );
        assert!(
            (p.w - x.sqrt()).abs() < 1e-5 * x.sqrt(),
            "K={k}: w {} vs {}",
            p.w,
            x.sqrt()
        );
        assert!((m.sm - 1.0 / ms).abs() < 1e-12);
        // Mt: (K−x)² + x is least at x = K − 1/2 (for K > 1/2), so Mt = K/√(K − 1/4).
        if k > 0.5 {
            let mt = peak_complementary_sensitivity(&l, &opts).unwrap();
            let want = k / (k - 0.25).sqrt();
            assert!(
                (mt.value - want).abs() < 1e-12 * want,
                "K={k}: Mt {} vs {want}",
                mt.value
            );
            assert!((mt.w - (k - 0.5).sqrt()).abs() < 1e-5 * (k - 0.5).sqrt());
        }
        // |T|² = K²/((K−x)² + x) = 10^{−0.3} (exactly −3 dB, not 1/2):
        // x² − (2K−1)x + K²(1 − 10^{0.3}) = 0.
        let cst = k * k * (1.0 - 10f64.powf(0.3));
        let xb = ((2.0 * k - 1.0) + ((2.0 * k - 1.0).powi(2) - 4.0 * cst).sqrt()) / 2.0;
        let bw = closed_loop_bandwidth(&l, &opts).unwrap().unwrap();
        // The reference is |T| at w_min = 1e-3 (= 1 − O(1e-6)), hence the tolerance.
        assert!(
            (bw - xb.sqrt()).abs() < 1e-5 * xb.sqrt(),
            "K={k}: bw {bw} vs {}",
            xb.sqrt()
        );
    }
}

#[test]
fn delayed_integrator_margins_through_frequency_model() {
    // L = K e^{−sT}/s: ωcp = K, pm = 90° − K T (deg); ωcg = π/(2T), gm = π/(2 T K).
    let (k, t) = (40.0, 6.402e-3);
    let l = FrequencyModel::gain(k)
        .unwrap()
        .times(FrequencyModel::power(-1.0).unwrap())
        .times(FrequencyModel::delay(t).unwrap());
    let m = stability_margins(&l, &GridOptions::default()).unwrap();
    assert!((m.wcp - k).abs() < 1e-10 * k);
    assert!((m.pm - (90.0 - (k * t).to_degrees())).abs() < 1e-9);
    assert!((m.wcg - PI / (2.0 * t)).abs() < 1e-9 * m.wcg);
    assert!((m.gm - PI / (2.0 * t * k)).abs() < 1e-9 * m.gm, "{}", m.gm);
}

#[test]
fn fractional_integrator_phase_margin() {
    // L = K s^{−α}: |L| = K ω^{−α} crosses 1 at ω = K^{1/α}, phase −απ/2: pm = 180° − 90°α.
    for (k, alpha) in [(5.0, 0.9), (2.0, 1.5), (0.3, 0.5)] {
        let l = FrequencyModel::gain(k)
            .unwrap()
            .times(FrequencyModel::power(-alpha).unwrap());
        let m = stability_margins(&l, &GridOptions::default()).unwrap();
        let wc = k.powf(1.0 / alpha);
        assert!((m.wcp - wc).abs() < 1e-10 * wc, "{} vs {wc}", m.wcp);
        assert!((m.pm - (180.0 - 90.0 * alpha)).abs() < 1e-9);
        assert!(m.gm.is_infinite());
    }
}

#[test]
fn fopid_forms_match_integer_pid_and_each_other() {
    let (kp, ki, kd) = (0.64, 19.6, 0.01);
    // λ = −1, μ = 1: Kp + Ki/s + Kd s = (Kd s² + Kp s + Ki)/s.
    let exact = FrequencyModel::fopid_parallel(kp, ki, -1.0, kd, 1.0).unwrap();
    let pid = Zpk::from_tf(&[kd, kp, ki], &[1.0, 0.0], Domain::Continuous).unwrap();
    for w in [0.01, 1.0, 63.0, 900.0] {
        let (a, b) = (exact.freq_response(w), pid.freq_response(w));
        assert!((a - b).norm() < 1e-12 * b.norm(), "w={w}: {a} vs {b}");
    }
    // Tuning form Kp[1 + Ki s^λ] + Kd s^μ equals the parallel form with Ki·Kp.
    let (lambda, mu) = (-0.9799, 0.4);
    let tuning = FrequencyModel::fopid_tuning(kp, ki, lambda, kd, mu).unwrap();
    let parallel = FrequencyModel::fopid_parallel(kp, kp * ki, lambda, kd, mu).unwrap();
    for w in [0.1, 10.0, 300.0] {
        let want = kp * (1.0 + ki * Complex64::new(0.0, w).powf(lambda))
            + kd * Complex64::new(0.0, w).powf(mu);
        assert!((tuning.freq_response(w) - want).norm() < 1e-12 * want.norm());
        assert!((parallel.freq_response(w) - want).norm() < 1e-12 * want.norm());
    }
    let e = FrequencyModel::fopid_parallel(kp, ki, f64::NAN, kd, mu).unwrap_err();
    assert!(e.to_string().contains("lambda"), "{e}");
    assert!(FrequencyModel::delay(-1e-3).is_err());
}

#[test]
fn feedback_model_equals_rational_closed_loop() {
    // The exact-model feedback node and the zpk feedback connection agree on a rational loop.
    let g = real_poles(3.0, &[0.0, -1.0, -2.0]);
    let t = feedback(&g, &unity(Domain::Continuous), FeedbackSign::Negative).unwrap();
    let tm = FrequencyModel::from(g).unity_feedback();
    for w in [0.1, 1.0, 1.5, 10.0] {
        let (a, b) = (tm.freq_response(w), t.freq_response(w));
        assert!((a - b).norm() < 1e-12 * b.norm());
    }
}

#[test]
fn discrete_loop_respects_nyquist() {
    // A ZOH-discretized loop: its grid stops below π/T, and at low frequency the hold acts as
    // a delay of T/2, so its gain margin matches the exact continuous loop
    // K e^{−sT/2}/(s(s+1)(s+2)) up to O((ωT)²); both lie below the undelayed 6/K = 3.
    let ts = 1e-3;
    let lc = real_poles(2.0, &[0.0, -1.0, -2.0]);
    let l = discretize(&lc, ts, Discretization::Zoh).unwrap();
    assert_eq!(l.nyquist_limit(), Some(PI / ts));
    let m = stability_margins(&l, &GridOptions::default()).unwrap();
    let delayed = FrequencyModel::from(lc).times(FrequencyModel::delay(ts / 2.0).unwrap());
    let md = stability_margins(&delayed, &GridOptions::default()).unwrap();
    assert!(
        (m.gm - md.gm).abs() < 1e-5 * md.gm,
        "gm {} vs {}",
        m.gm,
        md.gm
    );
    assert!(md.gm < 3.0 - 1e-3, "{}", md.gm);
    let bad = GridOptions::new(1e4, 1e5, 100).unwrap();
    assert!(stability_margins(&l, &bad).is_err());
    assert!(GridOptions::new(1.0, 0.5, 100).is_err());
}

/// Brute-force reference: margins by linear interpolation on a very dense grid.
fn brute(l: &Zpk) -> (f64, f64, f64) {
    let n = 400_000;
    let (a, b) = ((1e-3f64).ln(), (1e5f64).ln());
    let ws: Vec<f64> = (0..n)
        .map(|k| (a + (b - a) * k as f64 / (n - 1) as f64).exp())
        .collect();
    let vs: Vec<Complex64> = ws.iter().map(|&w| l.freq_response(w)).collect();
    let mut gm = f64::INFINITY;
    let mut pm = f64::INFINITY;
    let mut ms: f64 = 0.0;
    for k in 0..n - 1 {
        let (v0, v1) = (vs[k], vs[k + 1]);
        ms = ms.max(1.0 / (1.0 + v0).norm());
        if v0.im * v1.im < 0.0 {
            let f = v0.im / (v0.im - v1.im);
            let re = v0.re + f * (v1.re - v0.re);
            if re < 0.0 && (1.0 / -re).ln().abs() < gm.ln().abs() {
                gm = -1.0 / re;
            }
        }
        let (m0, m1) = (v0.norm().ln(), v1.norm().ln());
        if m0 * m1 < 0.0 {
            let f = m0 / (m0 - m1);
            let ph = v0.arg() + f * (v1 / v0).arg();
            let p = ph.to_degrees().rem_euclid(360.0) - 180.0;
            if p.abs() < pm.abs() {
                pm = p;
            }
        }
    }
    (gm, pm, ms)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn margins_match_dense_grid(
        k in 0.2f64..20.0,
        a in 0.1f64..10.0,
        b in 0.1f64..10.0,
        third in proptest::bool::ANY,
    ) {
        // Second order K/(s(s+a)) or third order K/(s(s+a)(s+b)) loops, closed-loop stable.
        let poles: Vec<f64> = if third { vec![0.0, -a, -b] } else { vec![0.0, -a] };
        let l = real_poles(k * a, &poles);
        let t = feedback(&l, &unity(Domain::Continuous), FeedbackSign::Negative).unwrap();
        prop_assume!(t.is_stable());
        let m = stability_margins(&l, &GridOptions::default()).unwrap();
        let (gm, pm, ms) = brute(&l);
        if gm.is_finite() {
            prop_assert!((m.gm - gm).abs() <= 1e-6 * gm, "gm {} vs brute {gm}", m.gm);
        } else {
            prop_assert!(m.gm.is_infinite());
        }
        prop_assert!((m.pm - pm).abs() <= 1e-4, "pm {} vs brute {pm}", m.pm);
        let got = 1.0 / m.sm;
        // The refined peak is at least every sample of the 400 000-point grid, it is the
        // sensitivity actually found at the reported frequency, and it is a local maximum
        // there (so neither a grid-resolution underestimate nor a misplaced value).
        let s_at = |w: f64| 1.0 / (1.0 + l.freq_response(w)).norm();
        prop_assert!(got >= ms * (1.0 - 1e-12), "Ms {got} below brute {ms}");
        prop_assert!((got - s_at(m.wsm)).abs() <= 1e-14 * got);
        for f in [1.0 - 1e-5, 1.0 - 1e-7, 1.0 + 1e-7, 1.0 + 1e-5] {
            prop_assert!(s_at(m.wsm * f) <= got * (1.0 + 1e-14), "not a maximum at w·{f}");
        }
        // And the dense grid's own estimate is as close as its spacing allows: some grid point
        // lies within half a spacing of the reported peak, so on a peak that falls off to both
        // sides the grid's best sample is at least the lower of |S| half a spacing either side.
        // (A fixed relative bound fails near instability, where the peak is as sharp as Ms.)
        let half = 0.5 * ((1e5f64).ln() - (1e-3f64).ln()) / (400_000.0 - 1.0);
        let floor = s_at(m.wsm * (-half).exp()).min(s_at(m.wsm * half.exp()));
        prop_assert!(ms >= floor * (1.0 - 1e-12), "brute Ms {ms} below {floor} (Ms {got})");
        // The closure route gives the same figures as the Zpk route.
        let f = FnResponse::new(|w: f64| l.freq_response(w));
        let mf = stability_margins(&f, &GridOptions::default()).unwrap();
        // (Compared through Debug so that NaN crossover frequencies compare equal.)
        prop_assert_eq!(format!("{mf:?}"), format!("{m:?}"));
    }
}

#[test]
fn unwrapped_phase_of_triple_lag() {
    // 1/(s+1)³: phase −3·atan ω, reaching below −180° without wrapping to +180°.
    let l = real_poles(1.0, &[-1.0, -1.0, -1.0]);
    let grid = gimbal_bench::lti::logspace(1e-2, 1e3, 200);
    let ph = gimbal_bench::lti::margins::unwrapped_phase_deg(&l, &grid);
    for (w, p) in grid.iter().zip(&ph) {
        let want = -3.0 * w.atan().to_degrees();
        assert!((p - want).abs() < 1e-9, "w={w}: {p} vs {want}");
    }
}
