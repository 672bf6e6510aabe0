//! Property tests over random α and orders for every approximation of s^α: stability and
//! minimum phase where the method promises them, exact integer operators at α = ±1, and the
//! in-band error against exact s^α bounded by the per-method figures measured and documented
//! in docs/approximations.md.

use std::f64::consts::PI;

use gimbal_bench::fractional::approx::{
    ApproxSpec, Method, Rule, carlson, cfe, pse, realize, response_error,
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
    // The integer part's roots are placed exactly at ±1 (0 apart in every realization); an
    // approximant's own root near DC (Matsuda's for α = −0.998 at 1 − 9.4e-10) is strictly
    // inside and must not count as one of them.
    let near = |r: &Complex64, x: f64| (r - x).norm() < 1e-12;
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

/// Found by the property below: α close to −1 puts Matsuda's lowest pole near DC (1 − 9.4e-10
/// in z); it is inside the circle, and the realization has no integer part to place at 1.
#[test]
fn a_near_integrator_pole_is_inside_the_circle_not_on_it() {
    let alpha = -0.99812015815311;
    let h = realize(&spec(Method::Matsuda, alpha, 8, None), Some(TS))
        .unwrap()
        .zpk;
    let largest = h.poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    assert!(largest < 1.0 && largest > 1.0 - 1e-8, "{:?}", h.poles);
    assert!(inside_except(&h.poles, 0, 0), "{:?}", h.poles);
    assert!(inside_except(&h.zeros, 0, 1), "{:?}", h.zeros);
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

    /// Carlson (β = ±1/q): stable and minimum phase once discretized.
    #[test]
    fn carlson_stable(q in 2usize..=5, neg in any::<bool>(), order in 1usize..=2) {
        let a = if neg { -1.0 } else { 1.0 } / q as f64;
        let r = realize(&spec(Method::Carlson, a, order, None), Some(TS)).unwrap();
        prop_assert!(r.zpk.is_stable() && r.zpk.is_minimum_phase());
    }

    /// Carlson for q = 2 is exact in magnitude at its centre ω_c = √(ωb ωh) (|H(jω_c)| =
    /// ω_c^β) after any number of iterations: the iterates keep H(u)·H(1/u) = 1 for u = s/ω_c.
    #[test]
    fn carlson_q2_exact_magnitude_at_the_centre(
        neg in any::<bool>(), order in 1usize..=3, lo in -3.0..0.0f64, decades in 1.0..6.0f64,
    ) {
        let beta = if neg { -0.5 } else { 0.5 };
        let (wb, wh) = (10f64.powf(lo), 10f64.powf(lo + decades));
        let h = carlson(beta, order, wb, wh).unwrap();
        let wc = (wb * wh).sqrt();
        let r = h.freq_response(wc).norm() / wc.powf(beta);
        prop_assert!((r - 1.0).abs() < 1e-9, "β={beta} N={order} ω_c={wc}: |H|/ω_c^β = {r}");
    }
}

/// Worst |dB| and |deg| over α on a 0.01 grid of (−1, 1) \ {0}, per order, as
/// docs/approximations.md measures them.
fn worst_over_alpha_grid(
    method: Method,
    rule: Option<Rule>,
    order: usize,
    ts: Option<f64>,
    (w0, w1): (f64, f64),
) -> (f64, f64) {
    (-99..=99)
        .filter(|i| *i != 0)
        .fold((0.0f64, 0.0f64), |(m, p), i| {
            let alpha = i as f64 / 100.0;
            let h = realize(&spec(method, alpha, order, rule), ts).unwrap().zpk;
            let (e, d) = worst(&h, alpha, w0, w1);
            (m.max(e), p.max(d))
        })
}

/// The two leading numbers of the docs/approximations.md table row that starts with `label`.
fn documented(label: &str) -> (String, String) {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/approximations.md"
    ))
    .unwrap();
    let row = doc
        .lines()
        .find(|l| l.starts_with(&format!("| {label} |")))
        .unwrap_or_else(|| panic!("docs/approximations.md has no row '{label}'"));
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    let lead = |c: &str| {
        c.trim_start_matches("≥ ")
            .split_whitespace()
            .next()
            .unwrap()
            .to_string()
    };
    (lead(cells[2]), lead(cells[3]))
}

/// Formats `x` with as many decimals as the documented figure `doc` has.
fn like(doc: &str, x: f64) -> String {
    let decimals = doc.split('.').nth(1).map_or(0, str::len);
    format!("{x:.decimals$}")
}

/// The tables "measured worst in-band error" of docs/approximations.md, recomputed: each
/// documented figure is the worst over N = 5…10 to its printed digits, and each order stays
/// under its own bound (measured, rounded up), so a regression at one order shows even when
/// another order is the worst.
#[test]
fn documented_in_band_errors_per_order() {
    let two_pi = 2.0 * PI;
    let discrete = (two_pi * 10.0, two_pi * 100.0);
    let continuous = (1e-2, 1e2);
    // (doc label, method, rule, T, band, per-order bounds N = 5…10 as (dB, deg)).
    type Row = (
        &'static str,
        Method,
        Option<Rule>,
        Option<f64>,
        (f64, f64),
        [(f64, f64); 6],
    );
    let rows: [Row; 9] = [
        (
            "ORA",
            Method::Oustaloup,
            None,
            None,
            continuous,
            PER_ORDER[0],
        ),
        (
            "refined ORA",
            Method::RefinedOustaloup,
            None,
            None,
            continuous,
            PER_ORDER[1],
        ),
        (
            "Matsuda",
            Method::Matsuda,
            None,
            None,
            continuous,
            PER_ORDER[2],
        ),
        ("Muir", Method::Muir, None, Some(TS), discrete, PER_ORDER[3]),
        (
            "CFE forward Euler",
            Method::Cfe,
            Some(Rule::Euler),
            Some(TS),
            discrete,
            PER_ORDER[4],
        ),
        (
            "CFE backward Euler",
            Method::Cfe,
            Some(Rule::BackwardEuler),
            Some(TS),
            discrete,
            PER_ORDER[5],
        ),
        (
            "CFE Tustin",
            Method::Cfe,
            Some(Rule::Tustin),
            Some(TS),
            discrete,
            PER_ORDER[6],
        ),
        (
            "CFE Al-Alaoui",
            Method::Cfe,
            Some(Rule::AlAlaoui),
            Some(TS),
            discrete,
            PER_ORDER[7],
        ),
        (
            "CFE implicit Adams",
            Method::Cfe,
            Some(Rule::Adams),
            Some(TS),
            discrete,
            PER_ORDER[8],
        ),
    ];
    let mut failures = Vec::new();
    for (label, m, rule, ts, band, bounds) in rows {
        let (doc_db, doc_deg) = documented(label);
        let (mut all_db, mut all_deg) = (0.0f64, 0.0f64);
        for (k, order) in (5..=10).enumerate() {
            let (db, deg) = worst_over_alpha_grid(m, rule, order, ts, band);
            println!("{label:20} N={order:2}: {db:.4} dB {deg:.3}°");
            if db > bounds[k].0 || deg > bounds[k].1 {
                failures.push(format!(
                    "{label} N={order}: {db:.4} dB, {deg:.3}° over its bound {:?}",
                    bounds[k]
                ));
            }
            (all_db, all_deg) = (all_db.max(db), all_deg.max(deg));
        }
        if like(&doc_db, all_db) != doc_db || like(&doc_deg, all_deg) != doc_deg {
            failures.push(format!(
                "{label}: measured {all_db:.4} dB / {all_deg:.3}°, docs say {doc_db} dB / {doc_deg}°"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Per-order worst errors (dB, deg) for N = 5…10, in the row order of the test above:
/// measured on the α grid and rounded up in the third significant digit.
const PER_ORDER: [[(f64, f64); 6]; 9] = [
    // ORA
    [
        (0.0429, 5.65),
        (0.0427, 5.65),
        (0.0428, 5.66),
        (0.0428, 5.66),
        (0.0428, 5.66),
        (0.0428, 5.66),
    ],
    // refined ORA
    [
        (0.914, 0.557),
        (0.914, 0.558),
        (0.914, 0.559),
        (0.914, 0.56),
        (0.914, 0.561),
        (0.914, 0.561),
    ],
    // Matsuda
    [
        (0.644, 4.8),
        (0.386, 2.37),
        (0.233, 1.36),
        (0.108, 0.847),
        (0.0681, 0.382),
        (0.0346, 0.239),
    ],
    // Muir
    [
        (1.77, 35.9),
        (1.77, 35.9),
        (1.77, 29.4),
        (1.77, 29.4),
        (1.77, 24.1),
        (1.77, 24.1),
    ],
    // CFE forward Euler
    [
        (0.257, 35.9),
        (0.142, 35.9),
        (0.142, 35.9),
        (0.142, 35.9),
        (0.142, 35.9),
        (0.142, 35.9),
    ],
    // CFE backward Euler
    [
        (0.257, 17.9),
        (0.142, 17.9),
        (0.142, 17.9),
        (0.142, 17.9),
        (0.142, 17.9),
        (0.142, 17.9),
    ],
    // CFE Tustin
    [
        (1.09, 2.74),
        (0.684, 1.82),
        (0.332, 1.77),
        (0.29, 1.57),
        (0.29, 1.03),
        (0.29, 0.516),
    ],
    // CFE Al-Alaoui
    [
        (0.4, 13.6),
        (0.0881, 13.6),
        (0.0556, 13.6),
        (0.0532, 13.6),
        (0.0417, 13.6),
        (0.0417, 13.6),
    ],
    // CFE implicit Adams
    [
        (1.23, 32.7),
        (1.23, 32.7),
        (1.23, 32.7),
        (1.23, 32.7),
        (1.23, 32.7),
        (1.23, 32.7),
    ],
];

/// Carlson q = 2, N = 3 (default band, ω_c = 1 rad/s) over [1e-2, 1e2] rad/s and PSE of every
/// rule, as docs/approximations.md tabulates them.
#[test]
fn documented_carlson_and_pse_errors() {
    let (doc_db, doc_deg) = documented("Carlson q = 2, N = 3, [1e-2, 1e2] rad/s");
    let (mut db, mut deg) = (0.0f64, 0.0f64);
    for beta in [-0.5, 0.5] {
        let h = realize(&spec(Method::Carlson, beta, 3, None), None)
            .unwrap()
            .zpk;
        let (e, d) = worst(&h, beta, 1e-2, 1e2);
        (db, deg) = (db.max(e), deg.max(d));
    }
    println!("Carlson q = 2, N = 3: {db:.4} dB, {deg:.3}°");
    assert_eq!(
        (like(&doc_db, db), like(&doc_deg, deg)),
        (doc_db.clone(), doc_deg.clone()),
        "Carlson: measured {db} dB / {deg}°"
    );
    // PSE: useless in 10–100 Hz at every order 5–10 and for every rule: the worst error over
    // α is at least the documented figures at each (rule, order); the least of them is printed.
    let (doc_db, doc_deg) = documented("PSE (any rule)");
    let (mut least_db, mut least_deg) = (f64::INFINITY, f64::INFINITY);
    for rule in Rule::ALL {
        for order in 5..=10 {
            let (e, d) = worst_over_alpha_grid(
                Method::Pse,
                Some(rule),
                order,
                Some(TS),
                (2.0 * PI * 10.0, 2.0 * PI * 100.0),
            );
            println!("PSE {rule} N={order}: {e:.2} dB {d:.1}°");
            (least_db, least_deg) = (least_db.min(e), least_deg.min(d));
        }
    }
    assert_eq!(
        (like(&doc_db, least_db), like(&doc_deg, least_deg)),
        (doc_db.clone(), doc_deg.clone()),
        "PSE: at least {least_db} dB / {least_deg}° at every rule and order"
    );
}

/// The generating functions of thesis table 3.2, written out (not from the crate's γ family
/// that builds CFE and PSE). Implicit Adams is printed there as `(2/3T)(1 − z⁻¹)/z^{−1/3}`, a
/// typesetting slip for `(2/3T)(1 − z⁻¹)/(1 − z⁻¹/3)`, which is what γ = 3/2 in eq 3.58 gives.
fn table_3_2(rule: Rule, z: Complex64, t: f64) -> Complex64 {
    let q = 1.0 / z; // z⁻¹
    match rule {
        Rule::Euler => (1.0 - q) / (t * q),
        Rule::BackwardEuler => (1.0 - q) / t,
        Rule::Tustin => 2.0 / t * (1.0 - q) / (1.0 + q),
        Rule::AlAlaoui => 8.0 / (7.0 * t) * (1.0 - q) / (1.0 + q / 7.0),
        Rule::Adams => 2.0 / (3.0 * t) * (1.0 - q) / (1.0 - q / 3.0),
    }
}

/// α = ±1 gives each rule's exact integer operator of table 3.2: (1 − z⁻¹)/T for backward
/// Euler, (z − 1)/T for forward Euler, (2/T)(1 − z⁻¹)/(1 + z⁻¹) for Tustin, and so on (CFE
/// and, for α = 1 where the series terminates, PSE).
#[test]
fn unit_alpha_is_the_rules_integer_operator() {
    for rule in Rule::ALL {
        for f in [0.3, 3.0, 30.0, 300.0] {
            let w = 2.0 * PI * f;
            let z = Complex64::from_polar(1.0, w * TS);
            let s = table_3_2(rule, z, TS);
            let g = rule.eval(z, TS);
            assert!(
                (g - s).norm() < 1e-12 * s.norm(),
                "{rule}: γ family {g} vs table 3.2 {s}"
            );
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
