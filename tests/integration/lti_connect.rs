//! Connections of zpk models: feedback and parallel against direct evaluation of the defining
//! formulas and against the polynomial route, series, minreal, and the error cases.

use gimbal_bench::lti::poly;
use gimbal_bench::lti::{
    Complex64, Discretization, Domain, FeedbackSign, Zpk, discretize, feedback, minreal, parallel,
    series, unity,
};

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// Largest distance from each wanted root to its nearest computed root, relative to 1 + |root|.
fn root_mismatch(got: &[Complex64], want: &[Complex64]) -> f64 {
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    want.iter()
        .map(|w| {
            got.iter()
                .map(|g| (g - w).norm())
                .fold(f64::INFINITY, f64::min)
                / (1.0 + w.norm())
        })
        .fold(0.0, f64::max)
}

/// A gimbal-like plant: 1/(J s) times two unit-DC-gain bi-quads (6th order... 5 poles).
fn plant() -> Zpk {
    let biquad = |fz: f64, zz: f64, fp: f64, zp: f64| {
        let (wn, wd) = (
            2.0 * std::f64::consts::PI * fz,
            2.0 * std::f64::consts::PI * fp,
        );
        let pair = |w: f64, z: f64| {
            let im = w * (1.0 - z * z).sqrt();
            vec![c(-z * w, im), c(-z * w, -im)]
        };
        Zpk::new(
            pair(wn, zz),
            pair(wd, zp),
            wd * wd / (wn * wn),
            Domain::Continuous,
        )
        .unwrap()
    };
    let integ = Zpk::new(vec![], vec![c(0.0, 0.0)], 1.0 / 0.0567, Domain::Continuous).unwrap();
    series(
        &series(&integ, &biquad(26.0, 0.05, 32.0, 0.08)).unwrap(),
        &biquad(112.0, 0.03, 115.0, 0.04),
    )
    .unwrap()
}

/// PI controller Kp (s + Ki)/s.
fn pi(kp: f64, ki: f64) -> Zpk {
    Zpk::new(vec![c(-ki, 0.0)], vec![c(0.0, 0.0)], kp, Domain::Continuous).unwrap()
}

#[test]
fn feedback_matches_formula_and_polynomial_route() {
    let g = plant();
    let k = pi(0.65, 20.0);
    let t = feedback(&g, &k, FeedbackSign::Negative).unwrap();
    assert_eq!(t.poles.len(), g.poles.len() + k.poles.len());
    // Pointwise: T = G / (1 + G K).
    for w in [0.1, 3.0, 50.0, 200.0, 700.0, 5000.0] {
        let (gw, kw) = (g.freq_response(w), k.freq_response(w));
        let want = gw / (1.0 + gw * kw);
        let got = t.freq_response(w);
        assert!(
            (got - want).norm() <= 1e-9 * want.norm(),
            "w={w}: {got} vs {want}"
        );
    }
    // Polynomial route: roots of D_G D_K + N_G N_K.
    let (ng, dg) = g.to_tf();
    let (nk, dk) = k.to_tf();
    let mut den = poly::mul(&dg, &dk);
    let nn = poly::mul(&ng, &nk);
    let off = den.len() - nn.len();
    for (i, v) in nn.iter().enumerate() {
        den[off + i] += v;
    }
    let poly_poles = poly::roots(&den);
    let m = root_mismatch(&t.poles, &poly_poles);
    eprintln!("continuous feedback: state-space vs polynomial poles {m:e}");
    assert!(m < 1e-12, "state-space vs polynomial poles differ by {m:e}");
}

#[test]
fn feedback_sign_and_biproper_gain() {
    // Positive feedback of 1/(s+1) with 0.5: 1/(s + 0.5).
    let g = Zpk::new(vec![], vec![c(-1.0, 0.0)], 1.0, Domain::Continuous).unwrap();
    let half = Zpk::gain_only(0.5, Domain::Continuous);
    let t = feedback(&g, &half, FeedbackSign::Positive).unwrap();
    assert!(root_mismatch(&t.poles, &[c(-0.5, 0.0)]) < 1e-15);
    assert!((t.gain - 1.0).abs() < 1e-15);
    // Biproper loop: G = 2(s+3)/(s+1), unity negative feedback: 2(s+3)/(3s + 7).
    let g = Zpk::new(
        vec![c(-3.0, 0.0)],
        vec![c(-1.0, 0.0)],
        2.0,
        Domain::Continuous,
    )
    .unwrap();
    let t = feedback(&g, &unity(Domain::Continuous), FeedbackSign::default()).unwrap();
    assert!(root_mismatch(&t.poles, &[c(-7.0 / 3.0, 0.0)]) < 1e-14);
    assert!((t.gain - 2.0 / 3.0).abs() < 1e-15);
    // Ill-posed: unit gain with unit positive feedback.
    let one = Zpk::gain_only(1.0, Domain::Continuous);
    let e = feedback(&one, &one, FeedbackSign::Positive).unwrap_err();
    assert!(e.to_string().contains("feedback loop"), "{e}");
    // An improper controller is refused with its name.
    let pid = Zpk::new(
        vec![c(-1.0, 0.0), c(-2.0, 0.0)],
        vec![c(0.0, 0.0)],
        1.0,
        Domain::Continuous,
    )
    .unwrap();
    let e = feedback(&g, &pid, FeedbackSign::Negative).unwrap_err();
    assert!(e.to_string().contains("controller"), "{e}");
    // Mixed domains are refused.
    let d = Zpk::gain_only(1.0, Domain::Discrete { ts: 1e-3 });
    assert!(feedback(&g, &d, FeedbackSign::Negative).is_err());
}

#[test]
fn discrete_feedback_poles_match_polynomial_route() {
    let ts = 1e-3;
    let gd = discretize(&plant(), ts, Discretization::Zoh).unwrap();
    let kd = discretize(&pi(0.65, 20.0), ts, Discretization::Tustin).unwrap();
    let t = feedback(&gd, &kd, FeedbackSign::Negative).unwrap();
    let (ng, dg) = gd.to_tf();
    let (nk, dk) = kd.to_tf();
    let mut den = poly::mul(&dg, &dk);
    let nn = poly::mul(&ng, &nk);
    let off = den.len() - nn.len();
    for (i, v) in nn.iter().enumerate() {
        den[off + i] += v;
    }
    // Discrete poles cluster near z = 1, where the polynomial route is at its worst; the
    // comparison tolerance reflects the polynomial route's accuracy, not the state space's.
    let m = root_mismatch(&t.poles, &poly::roots(&den));
    eprintln!("discrete feedback: state-space vs polynomial poles {m:e}");
    assert!(m < 1e-10, "{m:e}");
    for w in [1.0, 100.0, 1000.0, 3000.0] {
        let (gw, kw) = (gd.freq_response(w), kd.freq_response(w));
        let want = gw / (1.0 + gw * kw);
        assert!((t.freq_response(w) - want).norm() <= 1e-8 * want.norm());
    }
    assert!(t.is_stable());
}

#[test]
fn wide_band_feedback_stays_accurate() {
    // An Oustaloup-like 1/s^0.5 fit over 1e-3..1e3 rad/s (11 real zero/pole pairs) in a loop
    // with 1/(s+1): the closed loop, checked pointwise against G/(1+G K).
    let n = 11;
    let (wb, wh, alpha) = (1e-3f64, 1e3f64, -0.5f64);
    let mut zeros = Vec::new();
    let mut poles = Vec::new();
    for k in 0..n {
        let e = (k as f64 + 0.5 * (1.0 - alpha)) / n as f64;
        let f = (k as f64 + 0.5 * (1.0 + alpha)) / n as f64;
        zeros.push(c(-wb * (wh / wb).powf(e), 0.0));
        poles.push(c(-wb * (wh / wb).powf(f), 0.0));
    }
    let k = Zpk::new(zeros, poles, wh.powf(alpha), Domain::Continuous).unwrap();
    let g = Zpk::new(vec![], vec![c(-1.0, 0.0)], 1.0, Domain::Continuous).unwrap();
    let t = feedback(&g, &k, FeedbackSign::Negative).unwrap();
    let mut worst: f64 = 0.0;
    for w in gimbal_bench::lti::logspace(1e-4, 1e4, 81) {
        let (gw, kw) = (g.freq_response(w), k.freq_response(w));
        let want = gw / (1.0 + gw * kw);
        worst = worst.max((t.freq_response(w) - want).norm() / want.norm());
    }
    eprintln!("wide-band feedback: max relative error of T {worst:e}");
    // The polynomial route on the same loop, for the record (not asserted).
    let (ng, dg) = g.to_tf();
    let (nk, dk) = k.to_tf();
    let mut den = poly::mul(&dg, &dk);
    let nn = poly::mul(&ng, &nk);
    let off = den.len() - nn.len();
    for (i, v) in nn.iter().enumerate() {
        den[off + i] += v;
    }
    let mut zeros = g.zeros.clone();
    zeros.extend_from_slice(&k.poles);
    let tp = Zpk {
        zeros,
        poles: poly::roots(&den),
        gain: t.gain,
        domain: Domain::Continuous,
    };
    let mut worst_poly: f64 = 0.0;
    for w in gimbal_bench::lti::logspace(1e-4, 1e4, 81) {
        let (gw, kw) = (g.freq_response(w), k.freq_response(w));
        let want = gw / (1.0 + gw * kw);
        worst_poly = worst_poly.max((tp.freq_response(w) - want).norm() / want.norm());
    }
    eprintln!("wide-band feedback, polynomial route: max relative error of T {worst_poly:e}");
    assert!(worst < 1e-9, "relative error {worst:e}");
}

#[test]
fn parallel_sums_and_finds_zeros() {
    let a = Zpk::new(
        vec![c(-2.0, 0.0)],
        vec![c(-1.0, 1.0), c(-1.0, -1.0)],
        3.0,
        Domain::Continuous,
    )
    .unwrap();
    let b = Zpk::new(
        vec![],
        vec![c(-4.0, 0.0), c(-0.5, 0.0)],
        2.0,
        Domain::Continuous,
    )
    .unwrap();
    let p = parallel(&a, &b).unwrap();
    for w in [0.0, 0.3, 2.0, 40.0] {
        let want = a.freq_response(w) + b.freq_response(w);
        assert!((p.freq_response(w) - want).norm() <= 1e-12 * want.norm());
    }
    // Zeros of N_a D_b + N_b D_a by the polynomial route.
    let (na, da) = a.to_tf();
    let (nb, db) = b.to_tf();
    let x = poly::mul(&na, &db);
    let mut y = poly::mul(&nb, &da);
    let off = x.len() as isize - y.len() as isize;
    let mut sum = if off >= 0 { x.clone() } else { y.clone() };
    let other = if off >= 0 { &mut y } else { &mut x.clone() };
    let d = sum.len() - other.len();
    for (i, v) in other.iter().enumerate() {
        sum[d + i] += v;
    }
    let z = poly::roots(poly::trim_leading(&sum, 1e-14));
    assert!(root_mismatch(&p.zeros, &z) < 1e-12);
    assert!((p.gain - 3.0).abs() < 1e-12);

    // Leading terms cancel: 1/(s+1) − 1/(s+2) = 1/((s+1)(s+2)), no zeros, gain 1.
    let a = Zpk::new(vec![], vec![c(-1.0, 0.0)], 1.0, Domain::Continuous).unwrap();
    let b = Zpk::new(vec![], vec![c(-2.0, 0.0)], -1.0, Domain::Continuous).unwrap();
    let p = parallel(&a, &b).unwrap();
    assert!(p.zeros.is_empty(), "{:?}", p.zeros);
    assert!((p.gain - 1.0).abs() < 1e-12);
    // Biproper: (s+3)/(s+1) + 2 = (3s + 5)/(s+1).
    let a = Zpk::new(
        vec![c(-3.0, 0.0)],
        vec![c(-1.0, 0.0)],
        1.0,
        Domain::Continuous,
    )
    .unwrap();
    let p = parallel(&a, &Zpk::gain_only(2.0, Domain::Continuous)).unwrap();
    assert!(root_mismatch(&p.zeros, &[c(-5.0 / 3.0, 0.0)]) < 1e-14);
    assert!((p.gain - 3.0).abs() < 1e-14);
}

#[test]
fn parallel_with_shared_pole_and_minreal() {
    // 1/(s+1) + 2/(s+1): non-minimal (a zero at −1 cancels one pole); minreal gives 3/(s+1).
    let a = Zpk::new(vec![], vec![c(-1.0, 0.0)], 1.0, Domain::Continuous).unwrap();
    let b = Zpk::new(vec![], vec![c(-1.0, 0.0)], 2.0, Domain::Continuous).unwrap();
    let p = parallel(&a, &b).unwrap();
    assert_eq!(p.poles.len(), 2);
    assert!(root_mismatch(&p.zeros, &[c(-1.0, 0.0)]) < 1e-12);
    let m = minreal(&p, 1e-8).unwrap();
    assert_eq!((m.poles.len(), m.zeros.len()), (1, 0));
    assert!((m.freq_response(0.0).re - 3.0).abs() < 1e-12);
}

#[test]
fn discrete_realization_is_minimal() {
    // Three poles: one second-order and one first-order z⁻¹ section; the state space must
    // have three states, not four (a padded first-order row must not add a state at z = 0).
    let h = Zpk::new(
        vec![c(-1.0, 0.0)],
        vec![c(0.5, 0.0), c(0.7, 0.2), c(0.7, -0.2)],
        0.1,
        Domain::Discrete { ts: 1e-3 },
    )
    .unwrap();
    let ss = gimbal_bench::lti::StateSpace::from_zpk(&h).unwrap();
    assert_eq!(ss.order(), 3);
    for w in [0.0, 100.0, 2000.0] {
        assert!((ss.freq_response(w).unwrap() - h.freq_response(w)).norm() < 1e-12);
    }
}

/// A random proper zpk: `np` poles (a conjugate pair when `pair`), up to `np` real zeros.
fn random_zpk(gain: f64, re: &[f64], pair: Option<(f64, f64)>, zeros: &[f64]) -> Zpk {
    let mut poles: Vec<Complex64> = re.iter().map(|&p| c(p, 0.0)).collect();
    if let Some((r, i)) = pair {
        poles.push(c(r, i));
        poles.push(c(r, -i));
    }
    let nz = zeros.len().min(poles.len());
    let zeros = zeros[..nz].iter().map(|&z| c(z, 0.0)).collect();
    Zpk::new(zeros, poles, gain, Domain::Continuous).unwrap()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    #[test]
    fn connections_match_their_formulas(
        ga in -5.0f64..5.0, gb in 0.1f64..5.0,
        pa in proptest::collection::vec(-20.0f64..-0.05, 0..3),
        pb in proptest::collection::vec(-20.0f64..-0.05, 1..3),
        za in proptest::collection::vec(-30.0f64..30.0, 0..3),
        zb in proptest::collection::vec(-30.0f64..-0.1, 0..2),
        cr in -10.0f64..-0.1, ci in 0.5f64..30.0,
    ) {
        proptest::prop_assume!(ga.abs() > 0.05);
        let a = random_zpk(ga, &pa, Some((cr, ci)), &za);
        let b = random_zpk(gb, &pb, None, &zb);
        let p = parallel(&a, &b).unwrap();
        let t = feedback(&a, &b, FeedbackSign::Negative).unwrap();
        for w in [0.01, 0.7, 5.0, 60.0] {
            let (x, y) = (a.freq_response(w), b.freq_response(w));
            let sum = x + y;
            // Relative to the larger branch: cancellation in the sum limits what any method
            // can deliver relative to the sum itself.
            let scale = x.norm().max(y.norm());
            proptest::prop_assert!((p.freq_response(w) - sum).norm() <= 1e-9 * scale,
                "parallel at w={}: {} vs {}", w, p.freq_response(w), sum);
            let cl = x / (1.0 + x * y);
            proptest::prop_assert!((t.freq_response(w) - cl).norm() <= 1e-8 * cl.norm(),
                "feedback at w={}: {} vs {}", w, t.freq_response(w), cl);
        }
    }
}
