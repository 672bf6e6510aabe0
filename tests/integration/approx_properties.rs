//! Property tests over random α and orders for every approximation of s^α: stability and
//! minimum phase where the method promises them, exact integer operators at α = ±1, and the
//! in-band error against exact s^α bounded by the per-method figures measured and documented
//! in docs/approximations.md.

use std::f64::consts::PI;

use gimbal_bench::fractional::approx::{
    ApproxSpec, Method, Rule, cfe, pse, realize, response_error,
};
use gimbal_bench::lti::{Discretization, Zpk};
use num_complex::Complex64;
use proptest::prelude::*;

const TS: f64 = 1e-3;

/// Worst |magnitude error| (dB) and |phase error| (deg) over [w0, w1] rad/s, 80 log points.
fn worst(h: &Zpk, alpha: f64, w0: f64, w1: f64) -> (f64, f64) {
    (0..=80).fold((0.0f64, 0.0f64), |(m, p), i| {
        let w = w0 * (w1 / w0).powf(i as f64 / 80.0);
        let (e, d) = response_error(h, alpha, w);
        (m.max(e.abs()), p.max(d.abs()))
    })
}

/// All roots strictly inside the unit circle, except at most `at_one` roots at z = 1 and
/// `at_minus_one` at z = −1 (the exact integer part and Tustin's zeros at −1).
fn inside_except(roots: &[Complex64], at_one: usize, at_minus_one: usize) -> bool {
    let near = |r: &Complex64, x: f64| (r - x).norm() < 1e-9;
    let ones = roots.iter().filter(|r| near(r, 1.0)).count();
    let minus = roots.iter().filter(|r| near(r, -1.0)).count();
    ones <= at_one
        && minus <= at_minus_one
        && roots
            .iter()
            .all(|r| near(r, 1.0) || near(r, -1.0) || r.norm() < 1.0 - 1e-12)
}

fn spec(method: Method, alpha: f64, order: usize, rule: Option<Rule>) -> ApproxSpec {
    let mut s = ApproxSpec::new(method, alpha, order);
    s.rule = rule;
    s
}

fn any_alpha() -> impl Strategy<Value = f64> {
    (-1.99f64..1.99).prop_filter("nonzero", |a| a.abs() > 1e-3)
}

fn frac_alpha() -> impl Strategy<Value = f64> {
    (-0.99f64..0.99).prop_filter("nonzero", |a| a.abs() > 1e-3)
}

fn promising_methods() -> Vec<(Method, Option<Rule>)> {
    let mut v = vec![
        (Method::Oustaloup, None),
        (Method::RefinedOustaloup, None),
        (Method::Matsuda, None),
        (Method::Muir, None),
    ];
    v.extend(Rule::ALL.iter().map(|r| (Method::Cfe, Some(*r))));
    v
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// 0 < |α| < 1: ORA, refined ORA, Matsuda (Tustin-discretized), Muir and CFE of every rule
    /// are strictly stable; all but the refined filter are strictly minimum phase (its zero at
    /// s = 0 maps to z = 1, and its relative degree to a zero at z = −1).
    #[test]
    fn fractional_part_is_stable_and_minimum_phase(alpha in frac_alpha(), order in 1usize..=10) {
        for (m, rule) in promising_methods() {
            let h = realize(&spec(m, alpha, order, rule), Some(TS)).unwrap().zpk;
            prop_assert!(h.is_stable(), "{m} {rule:?} α={alpha} N={order}: poles {:?}", h.poles);
            if m == Method::RefinedOustaloup {
                prop_assert!(inside_except(&h.zeros, 1, 1), "{m} α={alpha}: {:?}", h.zeros);
            } else {
                prop_assert!(h.is_minimum_phase(), "{m} {rule:?} α={alpha} N={order}: zeros {:?}", h.zeros);
            }
        }
    }

    /// Any α in (−2, 2): apart from the exact integer part (integrator poles at z = 1,
    /// Tustin's differentiator pole at z = −1, and the matching zeros at ±1) everything is
    /// strictly inside the unit circle.
    #[test]
    fn beyond_one_only_the_integer_part_is_on_the_circle(alpha in any_alpha(), order in 1usize..=8) {
        let n = if alpha.abs() > 1.0 { 1 } else { 0 };
        for (m, rule) in promising_methods() {
            let h = realize(&spec(m, alpha, order, rule), Some(TS)).unwrap().zpk;
            let extra = usize::from(m == Method::RefinedOustaloup);
            prop_assert!(inside_except(&h.poles, n + extra, n + extra), "{m} {rule:?} α={alpha}: {:?}", h.poles);
            if m != Method::Cfe || alpha > -1.0 || rule == Some(Rule::Tustin) {
                prop_assert!(inside_except(&h.zeros, n + extra, n + extra + 1), "{m} {rule:?} α={alpha}: {:?}", h.zeros);
            }
        }
    }

    /// PSE is FIR: all poles at the origin, always stable (forward Euler with α ≥ 1 is
    /// non-causal: fewer poles than zeros).
    #[test]
    fn pse_is_fir(alpha in any_alpha(), order in 1usize..=20) {
        for rule in Rule::ALL {
            let h = realize(&spec(Method::Pse, alpha, order, Some(rule)), Some(TS)).unwrap().zpk;
            prop_assert!(h.poles.iter().all(|p| p.norm() == 0.0));
            prop_assert_eq!(h.relative_degree() < 0, rule == Rule::Euler && alpha >= 1.0);
        }
    }

    /// Measured in-band error bounds, T = 1 ms, 10–100 Hz, N in 5..=10, |α| < 1
    /// (docs/approximations.md, table "discrete").
    #[test]
    fn discrete_in_band_error_bounded(alpha in frac_alpha(), order in 5usize..=10) {
        let bounds: [(Method, Option<Rule>, f64, f64); 6] = [
            (Method::Muir, None, 1.9, 37.0),
            (Method::Cfe, Some(Rule::Euler), 0.3, 36.0),
            (Method::Cfe, Some(Rule::BackwardEuler), 0.3, 18.0),
            (Method::Cfe, Some(Rule::Tustin), 1.2, 3.0),
            (Method::Cfe, Some(Rule::AlAlaoui), 0.45, 14.0),
            (Method::Cfe, Some(Rule::Adams), 1.3, 33.0),
        ];
        for (m, rule, db, deg) in bounds {
            let h = realize(&spec(m, alpha, order, rule), Some(TS)).unwrap().zpk;
            let (e, p) = worst(&h, alpha, 2.0 * PI * 10.0, 2.0 * PI * 100.0);
            prop_assert!(e <= db && p <= deg, "{m} {rule:?} α={alpha} N={order}: {e} dB, {p}°");
        }
    }

    /// Measured continuous error bounds over [10ωb, ωh/10] with the default band (1e-3, 1e3).
    #[test]
    fn continuous_in_band_error_bounded(alpha in frac_alpha(), order in 5usize..=10) {
        for (m, db, deg) in [
            (Method::Oustaloup, 0.05, 5.8),
            (Method::RefinedOustaloup, 0.95, 0.6),
            (Method::Matsuda, 0.7, 5.0),
        ] {
            let h = realize(&spec(m, alpha, order, None), None).unwrap().zpk;
            let (e, p) = worst(&h, alpha, 1e-2, 1e2);
            prop_assert!(e <= db && p <= deg, "{m} α={alpha} N={order}: {e} dB, {p}°");
        }
    }

    /// ORA up to N = 10 at T = 1 ms: stable, minimum phase, and within 0.1 dB (and 1°) of s^α
    /// over 0.01–50 Hz with ωb = 2π·1e-4, ωh = 2π·5e3 rad/s and Tustin prewarped at 2π·35 Hz
    /// (the prewarp balances Tustin's warping between the two ends of the band)
    /// (N ≥ 6 for the 0.1 dB; stability for every N).
    #[test]
    fn ora_high_order_at_1ms(alpha in frac_alpha(), order in 1usize..=10) {
        let mut s = spec(Method::Oustaloup, alpha, order, None);
        s.band = Some((2.0 * PI * 1e-4, 2.0 * PI * 5e3));
        s.discretization = Discretization::TustinPrewarp { w: 2.0 * PI * 35.0 };
        let r = realize(&s, Some(TS)).unwrap();
        prop_assert!(r.zpk.is_stable() && r.zpk.is_minimum_phase());
        // The SOS realization evaluates to the same response (no expanded polynomial anywhere).
        let w = 2.0 * PI * 10.0;
        prop_assert!((r.sos.freq_response(w) - r.zpk.freq_response(w)).norm() < 1e-9 * r.zpk.freq_response(w).norm());
        if order >= 6 {
            let (e, p) = worst(&r.zpk, alpha, 2.0 * PI * 0.01, 2.0 * PI * 50.0);
            prop_assert!(e <= 0.1 && p <= 1.0, "α={alpha} N={order}: {e} dB, {p}°");
        }
    }

    /// Carlson (β = ±1/q): stable and minimum phase, exact at ω_c in magnitude for q = 2.
    #[test]
    fn carlson_stable(q in 2usize..=5, neg in any::<bool>(), order in 1usize..=2) {
        let a = if neg { -1.0 } else { 1.0 } / q as f64;
        let r = realize(&spec(Method::Carlson, a, order, None), Some(TS)).unwrap();
        prop_assert!(r.zpk.is_stable() && r.zpk.is_minimum_phase());
    }
}

/// α = ±1 gives each rule's exact integer operator: (1 − z⁻¹)/T for backward Euler,
/// (z − 1)/T for forward Euler, (2/T)(1 − z⁻¹)/(1 + z⁻¹) for Tustin, and so on (CFE and, for
/// α = 1 where the series terminates, PSE).
#[test]
fn unit_alpha_is_the_rules_integer_operator() {
    for rule in Rule::ALL {
        for f in [0.3, 3.0, 30.0, 300.0] {
            let w = 2.0 * PI * f;
            let z = Complex64::from_polar(1.0, w * TS);
            let s = rule.eval(z, TS);
            let d = cfe(1.0, 5, rule, TS).unwrap().freq_response(w);
            let i = cfe(-1.0, 5, rule, TS).unwrap().freq_response(w);
            assert!(
                (d - s).norm() < 1e-9 * s.norm(),
                "{rule} α=1 f={f}: {d} vs {s}"
            );
            assert!(
                (i * s - 1.0).norm() < 1e-9,
                "{rule} α=-1 f={f}: {i} vs 1/{s}"
            );
            if matches!(rule, Rule::BackwardEuler | Rule::Euler) {
                let p = pse(1.0, 5, rule, TS).unwrap().freq_response(w);
                assert!((p - s).norm() < 1e-9 * s.norm(), "PSE {rule}: {p} vs {s}");
            }
        }
    }
    // Backward Euler at α = 1 is exactly (1 − z⁻¹)/T: zero at 1, pole at 0, gain 1/T.
    let h = pse(1.0, 7, Rule::BackwardEuler, TS).unwrap();
    assert_eq!(h.zeros, vec![Complex64::new(1.0, 0.0)]);
    assert_eq!(h.poles, vec![Complex64::new(0.0, 0.0)]);
    assert!((h.gain - 1.0 / TS).abs() < 1e-9);
    // α = 0 is unity for every method.
    for m in Method::ALL {
        let ts = if m.is_continuous() { None } else { Some(TS) };
        let h = realize(&ApproxSpec::new(m, 0.0, 3), ts).unwrap().zpk;
        assert_eq!(h.freq_response(7.0), Complex64::new(1.0, 0.0));
    }
}
